"""A Skydio-X2-like quadrotor in the scene's MuJoCo model, tracking the planner's acceleration.

Airframe (MuJoCo Menagerie ``skydio_x2/x2.xml``): 1.325 kg, four rotor sites at (+-0.14, +-0.18) m,
motors with ``ctrlrange 0 13`` N and a yaw reaction torque of 0.0201 N m per N. Menagerie's gear
signs put equal-sign rotors on the same edge, which makes yaw and roll torques collinear
(menagerie issue #219); here equal signs sit on the diagonals, as in its fix (PR #220).

Each planner period the commanded acceleration ``a1`` and the previous one ``a0`` define the
reference: constant acceleration ``(a0 + a1)/2`` from the last reference state, which is exactly
the paper's trapezoid (``trapezoid_at``), so the reference trajectory *is* the point-mass trajectory.
The geometric SE(3) controller (``sim.vehicles.control``) runs at every physics substep on that
reference with ``(a0 + a1)/2`` as feed-forward. Free-joint state: ``qpos = [x, y, z, w, qx, qy, qz]``
(MuJoCo quaternion ``[w, x, y, z]``, body -> world), ``qvel = [v_world (3), omega_body (3)]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from scenes.constants import PHYSICS_DT_S, PLANNER_DT_S
from scenes.mjcf import CONTACT_BIT, GROUP_VEHICLE
from scenes.scene import Scene
from sim.vehicles.base import VehicleState, as_command, body_geoms, trapezoid_at, vehicle_in_contact
from sim.vehicles.control import ControllerGains, allocation_matrix, geometric_control, mix

BODY_NAME = "mav"
_LEVEL_WXYZ = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class QuadrotorConfig:
    dt_s: float = PLANNER_DT_S         # planner period, rmp_dl planner.dt
    physics_dt_s: float = PHYSICS_DT_S  # 500 Hz physics and control (the scene's MuJoCo timestep)
    mass_kg: float = 1.325             # Menagerie x2: 4 x 0.25 rotors + 0.325 body
    inertia_kgm2: tuple[float, float, float] = (0.0367, 0.0254, 0.0605)  # Menagerie x2, diagonal
    rotor_xy_m: tuple[tuple[float, float], ...] = ((-0.14, -0.18), (-0.14, 0.18), (0.14, 0.18), (0.14, -0.18))
    yaw_coeff_m: tuple[float, float, float, float] = (-0.0201, 0.0201, -0.0201, 0.0201)  # menagerie PR #220
    thrust_min_n: float = 0.0          # Menagerie x2 motor ctrlrange
    thrust_max_n: float = 13.0
    rotor_idle_n: float = 1.0          # per-rotor moment authority the mixer keeps (control.mix)
    robot_radius_m: float = 0.1        # collision sphere; X2 core boxes reach ~0.13 m (rotor tips 0.36 m)
    motor_tau_s: float = 0.02          # first-order rotor lag; 0 = thrust follows the command at once
    drag_coeff_nspm: float = 0.0       # linear drag F = -c v (N per m/s); 0 = off
    gravity_mps2: float = 9.81         # MuJoCo default |gravity|
    yaw_rad: float = 0.0               # heading held by the controller
    gains: ControllerGains = field(default_factory=ControllerGains)


def add_quadrotor(spec: mujoco.MjSpec, cfg: QuadrotorConfig) -> None:
    """Add the body ``BODY_NAME`` (free joint, collision sphere, rotor sites) and its motors to ``spec``.

    Inertia is explicit (COM at the body origin); the sphere is massless, in ``GROUP_VEHICLE``, and
    contacts obstacles through ``CONTACT_BIT``. Sets the physics timestep and gravity.
    """
    spec.option.timestep = cfg.physics_dt_s
    spec.option.gravity = [0.0, 0.0, -cfg.gravity_mps2]
    body = spec.worldbody.add_body(name=BODY_NAME, pos=[0.0, 0.0, 0.0], mass=cfg.mass_kg,
                                   inertia=list(cfg.inertia_kgm2), ipos=[0.0, 0.0, 0.0],
                                   explicitinertial=True)
    body.add_freejoint(name=f"{BODY_NAME}_root")
    body.add_geom(name=f"{BODY_NAME}_hull", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                  size=[cfg.robot_radius_m, 0, 0], density=0.0, group=GROUP_VEHICLE,
                  contype=CONTACT_BIT, conaffinity=CONTACT_BIT, rgba=[0.9, 0.3, 0.2, 1.0])
    for i, ((x, y), c) in enumerate(zip(cfg.rotor_xy_m, cfg.yaw_coeff_m, strict=True)):
        site = f"{BODY_NAME}_thrust{i + 1}"
        body.add_site(name=site, pos=[x, y, 0.0])
        act = spec.add_actuator(name=site, target=site, trntype=mujoco.mjtTrn.mjTRN_SITE,
                                gear=[0, 0, 1, 0, 0, c], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                ctrlrange=[cfg.thrust_min_n, cfg.thrust_max_n])
        if cfg.motor_tau_s > 0.0:
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            act.dynprm = [cfg.motor_tau_s] + [0.0] * 9


class Quadrotor:
    """The quadrotor flown in ``scene``; ``model``/``data`` hold scene + vehicle (sense with them).

    Collision in a period: a contact between the vehicle sphere and any scene geom at any physics
    substep (or, after a reset, at the start pose).
    """

    name = "quadrotor"

    def __init__(self, scene: Scene, cfg: QuadrotorConfig = QuadrotorConfig()) -> None:
        n_sub = cfg.dt_s / cfg.physics_dt_s
        if abs(n_sub - round(n_sub)) > 1e-9 or round(n_sub) < 1:
            raise ValueError(f"dt_s {cfg.dt_s} is not a multiple of physics_dt_s {cfg.physics_dt_s}")
        self.cfg, self.dt_s, self.n_substeps = cfg, cfg.dt_s, int(round(n_sub))
        spec = scene.mj_spec()
        add_quadrotor(spec, cfg)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.body_id = int(self.model.body(BODY_NAME).id)
        jnt = int(self.model.body_jntadr[self.body_id])
        self._qadr, self._vadr = int(self.model.jnt_qposadr[jnt]), int(self.model.jnt_dofadr[jnt])
        self._geoms = body_geoms(self.model, self.body_id)
        b = allocation_matrix(np.asarray(cfg.rotor_xy_m), np.asarray(cfg.yaw_coeff_m))
        self._b_inv = np.linalg.inv(b)
        self._inertia = np.asarray(cfg.inertia_kgm2, float)
        self.reset(np.zeros(3))

    # -- state ---------------------------------------------------------------------------------
    def _pose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position (3,), quaternion [w,x,y,z] (4,), world velocity (3,), body angular velocity (3,)."""
        q, v = self.data.qpos, self.data.qvel
        a, d = self._qadr, self._vadr
        return q[a:a + 3].copy(), q[a + 3:a + 7].copy(), v[d:d + 3].copy(), v[d + 3:d + 6].copy()

    def _state(self, collided: bool) -> VehicleState:
        x, quat, v, w = self._pose()
        return VehicleState(time_s=self._t, position_m=x, velocity_mps=v, quat_wxyz=quat,
                            angular_velocity_radps=w, collided=collided)

    @property
    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """The tracked reference (position (3,) m, velocity (3,) m/s) at the current time."""
        return self._x_ref.copy(), self._v_ref.copy()

    def planner_state(self, state: VehicleState) -> tuple[np.ndarray, np.ndarray]:
        """The tracked ``reference``: the body tracks the trajectory the commands define; feeding the
        planner the lagging body state instead makes the goal damping act on the wrong velocity and
        the reference diverges."""
        return self.reference

    def reset(self, start_m: np.ndarray) -> VehicleState:
        """At rest and level at ``start_m`` (3,) m, yaw 0, rotors at hover thrust."""
        mujoco.mj_resetData(self.model, self.data)
        a = self._qadr
        self.data.qpos[a:a + 3] = np.asarray(start_m, float).reshape(3)
        self.data.qpos[a + 3:a + 7] = _LEVEL_WXYZ
        hover = self.cfg.mass_kg * self.cfg.gravity_mps2 / 4.0
        self.data.ctrl[:] = hover
        if self.model.na:
            self.data.act[:] = hover
        mujoco.mj_forward(self.model, self.data)
        self._x_ref, self._v_ref = self.data.qpos[a:a + 3].copy(), np.zeros(3)
        self._a_prev, self._t = np.zeros(3), 0.0
        self.last_rotor_thrust_n = np.full(4, hover)
        return self._state(vehicle_in_contact(self.data, self._geoms))

    # -- one planner period --------------------------------------------------------------------
    def _control(self, x_ref: np.ndarray, v_ref: np.ndarray, a_ff: np.ndarray) -> np.ndarray:
        """Rotor thrust commands (4,) N for the current MuJoCo state and the reference."""
        x, _, v, w = self._pose()
        rot = self.data.xmat[self.body_id].reshape(3, 3)
        c = self.cfg
        thrust, moment, _ = geometric_control(rot, w, x - x_ref, v - v_ref, a_ff, c.mass_kg, self._inertia,
                                              c.gravity_mps2, c.gains, c.yaw_rad)
        return mix(self._b_inv, thrust, moment, c.thrust_min_n, c.thrust_max_n, c.rotor_idle_n)

    def step(self, accel_mps2: np.ndarray) -> VehicleState:
        """Track one planner period of the commanded world acceleration (3,) m/s^2.

        Per substep: control on the current state -> ``mj_step2`` (actuation, contacts' forces,
        integration) -> ``mj_step1`` (new poses and contacts), so ``data`` always matches the state.
        """
        a1 = as_command(accel_mps2)
        a_mean = 0.5 * (self._a_prev + a1)
        x0, v0, h = self._x_ref, self._v_ref, self.cfg.physics_dt_s
        collided = False
        for k in range(self.n_substeps):
            x_ref, v_ref = trapezoid_at(x0, v0, a_mean, k * h)
            f = self._control(x_ref, v_ref, a_mean)
            self.data.ctrl[:] = f
            self.last_rotor_thrust_n = f
            d = self._vadr
            self.data.xfrc_applied[self.body_id, :3] = -self.cfg.drag_coeff_nspm * self.data.qvel[d:d + 3]
            mujoco.mj_step2(self.model, self.data)
            mujoco.mj_step1(self.model, self.data)
            collided = collided or vehicle_in_contact(self.data, self._geoms)
        self._x_ref, self._v_ref = trapezoid_at(x0, v0, a_mean, self.dt_s)
        self._a_prev = a1.copy()
        self._t += self.dt_s
        return self._state(collided)
