"""Vehicles of the closed loop: the paper's point mass and a quadrotor, behind one ``Vehicle`` protocol.

``make_vehicle(kind, scene, cfg)`` is the one dispatch: ``kind`` in ``VEHICLE_KINDS``; ``cfg`` is
that kind's config (``PointMassConfig``/``QuadrotorConfig``), defaults when ``None``.
"""

from __future__ import annotations

from scenes.scene import Scene
from sim.vehicles.base import Vehicle, VehicleState
from sim.vehicles.control import ControllerGains
from sim.vehicles.pointmass import PointMass, PointMassConfig
from sim.vehicles.quadrotor import Quadrotor, QuadrotorConfig

_REGISTRY = {"pointmass": (PointMass, PointMassConfig), "quadrotor": (Quadrotor, QuadrotorConfig)}
VEHICLE_KINDS = tuple(_REGISTRY)
VEHICLE_CONFIGS = {kind: cfg_cls for kind, (_, cfg_cls) in _REGISTRY.items()}  # kind -> its config type


def make_vehicle(kind: str, scene: Scene, cfg: PointMassConfig | QuadrotorConfig | None = None) -> Vehicle:
    """The vehicle ``kind`` ('pointmass' | 'quadrotor') in ``scene``, configured by ``cfg``."""
    if kind not in _REGISTRY:
        raise ValueError(f"unknown vehicle {kind!r}; choose one of {', '.join(VEHICLE_KINDS)}")
    cls, cfg_cls = _REGISTRY[kind]
    if cfg is None:
        cfg = cfg_cls()
    if not isinstance(cfg, cfg_cls):
        raise TypeError(f"vehicle {kind!r} takes a {cfg_cls.__name__}, got {type(cfg).__name__}")
    return cls(scene, cfg)


__all__ = ["VEHICLE_CONFIGS", "VEHICLE_KINDS", "ControllerGains", "PointMass", "PointMassConfig", "Quadrotor",
           "QuadrotorConfig", "Vehicle", "VehicleState", "make_vehicle"]
