"""A Skydio-X2-like quadrotor in the scene's MuJoCo model, tracking the planner's acceleration.

Airframe (MuJoCo Menagerie ``skydio_x2/x2.xml``): 1.325 kg, four rotor sites at (+-0.14, +-0.18) m,
motors with ``ctrlrange 0 13`` N and a yaw reaction torque of 0.0201 N m per N. Menagerie's gear
signs put equal-sign rotors on the same edge, which makes yaw and roll torques collinear
(menagerie issue #219); here equal signs sit on the diagonals, as in its fix (PR #220).

Each planner period the commanded acceleration ``a1`` and the previous one ``a0`` define the
reference: constant acceleration ``(a0 + a1)/2`` from the last reference state, which is exactly
the paper's trapezoid (``trapezoid_at``), so the reference trajectory *is* the point-mass trajectory.
The geometric SE(3) controller (``sim.vehicles.control``) runs at every physics substep on that
reference with ``(a0 + a1)/2`` as feed-forward. With ``ff_lead_s`` > 0 (the fidelity study's
reference-shaping lever) the feed-forward leads by that time constant, ``a_ff = a + lead da/dt``
(a first-order lead ``1 + lead s``; ``da/dt`` is the change of the period's mean acceleration over one
planner period), against the lag with which the attitude loop turns the thrust to a new command;
the position and velocity reference stay the trapezoid's.

With ``plan_from = "state"`` (the fidelity study's rung) the planner plans from the body's
estimated state, and the reference restarts each period from what the planner planned from, so
the loop closes through the body: the planner sees tracking error, disturbances and estimation
noise. Restarting at the raw estimate every period is unstable: the goal policy's velocity damping
(beta = 15 1/s) then acts through the attitude loop (w_n 15 rad/s), the rotor lag and the planner's
period, whose phase lag at 15 rad/s exceeds 180 deg, and the body oscillates into the obstacles.
So the planner's state is the reference pulled toward the estimate as a first-order filter,
``x <- x + k (x_est - x)`` (likewise v), ``k = 1 - exp(-dt / state_blend_tau_s)``: the body's state
at low frequency, the reference model's at high frequency (a complementary filter). 0.5 s (2 rad/s)
keeps the correction loop well below the attitude crossover; ``state_blend_tau_s = 0`` restarts at
the raw estimate. Drag and wind: ``sim.vehicles.aero``.
Free-joint state: ``qpos = [x, y, z, w, qx, qy, qz]``
(MuJoCo quaternion ``[w, x, y, z]``, body -> world), ``qvel = [v_world (3), omega_body (3)]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from scenes.constants import PHYSICS_DT_S, PLANNER_DT_S
from scenes.mjcf import CONTACT_BIT, GROUP_VEHICLE
from scenes.scene import Scene
from sim.configtree import later
from sim.vehicles.aero import Wind, WindConfig, parasitic_drag, rotor_drag
from sim.vehicles.base import (
    VehicleState,
    as_command,
    body_geoms,
    trapezoid_at,
    vehicle_contact_point,
    vehicle_in_contact,
)
from sim.vehicles.control import (
    ControllerGains,
    allocation_matrix,
    geometric_control,
    integral_step,
    mix,
    thrust_envelope,
)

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
    motor_tau_s: float = 0.02          # first-order rotor lag; 0 = at once (RotorPy Hummingbird: 0.005 s)
    drag_coeff_nspm: float = 0.0       # rotor drag at hover, N/(m/s) in-plane (aero.ROTOR_DRAG_NSPM)
    parasitic_drag_nspm2: tuple[float, float, float] = later((0.0, 0.0, 0.0))  # aero.PARASITIC_DRAG_NSPM2
    wind: WindConfig = later(default_factory=WindConfig)
    plan_from: str = later("reference")     # reference (the tracked trajectory) | state (the body's)
    state_blend_tau_s: float = later(0.5)   # plan_from state: time constant of the pull to the estimate
    accel_envelope: bool = later(False)     # the reference flies the command held to the thrust envelope
    ff_lead_s: float = later(0.0)           # lead of the feed-forward acceleration (module doc); 0 = none
    gravity_mps2: float = 9.81         # MuJoCo default |gravity|
    yaw_rad: float = 0.0               # heading held by the controller
    gains: ControllerGains = field(default_factory=ControllerGains)

    def __post_init__(self) -> None:
        if self.plan_from not in ("reference", "state"):
            raise ValueError(f"plan_from must be 'reference' or 'state', got {self.plan_from!r}")
        if self.ff_lead_s < 0:
            raise ValueError(f"ff_lead_s must be >= 0, got {self.ff_lead_s}")
        if self.state_blend_tau_s < 0:
            raise ValueError(f"state_blend_tau_s must be >= 0, got {self.state_blend_tau_s}")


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
    substep (or, after a reset, at the start pose); ``first_contact_m`` (3,) keeps where the
    episode's first contact was (None before one).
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
        self.reset(np.zeros(3), rng=np.random.default_rng(0))  # a placeholder pose; the loop resets

    # -- state ---------------------------------------------------------------------------------
    def _pose(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position (3,), quaternion [w,x,y,z] (4,), world velocity (3,), body angular velocity (3,)."""
        q, v = self.data.qpos, self.data.qvel
        a, d = self._qadr, self._vadr
        return q[a:a + 3].copy(), q[a + 3:a + 7].copy(), v[d:d + 3].copy(), v[d + 3:d + 6].copy()

    def _state(self, collided: bool) -> VehicleState:
        x, quat, v, w = self._pose()
        return VehicleState(time_s=self._t, position_m=x, velocity_mps=v, quat_wxyz=quat,
                            angular_velocity_radps=w, collided=collided,
                            tracking_error_m=float(np.linalg.norm(x - self._x_ref)))

    def _aero_force(self) -> np.ndarray:
        """World-frame drag force (3,) N on the body at the current state and wind."""
        c = self.cfg
        if c.drag_coeff_nspm <= 0 and not any(c.parasitic_drag_nspm2):
            return np.zeros(3)
        rot = self.data.xmat[self.body_id].reshape(3, 3)
        v_air = self.data.qvel[self._vadr:self._vadr + 3] - self.wind.velocity_mps
        hover = c.mass_kg * c.gravity_mps2 / 4.0
        thrust = self.data.actuator_force[:4]  # the rotors' actual thrust, after their lag
        return rotor_drag(rot, v_air, thrust, hover, c.drag_coeff_nspm) + parasitic_drag(rot, v_air,
                                                                                       c.parasitic_drag_nspm2)

    @property
    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """The tracked reference (position (3,) m, velocity (3,) m/s) at the current time."""
        return self._x_ref.copy(), self._v_ref.copy()

    def planner_state(self, state: VehicleState,
                      measured: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``plan_from = "reference"``: the tracked ``reference``, the trajectory the commands define.
        ``"state"``: the reference pulled toward the ``measured`` body state (``state``'s own when
        ``None``), which becomes the reference the next period starts from (module doc)."""
        if self.cfg.plan_from == "state":
            x, v = measured if measured is not None else (state.position_m, state.velocity_mps)
            tau = self.cfg.state_blend_tau_s
            k = 1.0 if tau <= 0 else 1.0 - float(np.exp(-self.dt_s / tau))
            self._x_ref = self._x_ref + k * (np.asarray(x, float) - self._x_ref)
            self._v_ref = self._v_ref + k * (np.asarray(v, float) - self._v_ref)
        return self.reference

    def reset(self, start_m: np.ndarray, rng: np.random.Generator | None = None) -> VehicleState:
        """At rest and level at ``start_m`` (3,) m, yaw 0, rotors at hover thrust; ``rng`` draws the
        episode's wind (needed when ``cfg.wind`` is on)."""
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
        self._a_prev, self._a_mean_prev, self._t = np.zeros(3), np.zeros(3), 0.0
        self._a_int = np.zeros(3)  # the controller's integral term (ControllerGains.k_i_per_s3), m/s^2
        self.last_rotor_thrust_n = np.full(4, hover)
        self.wind = Wind(self.cfg.wind, rng)
        self.first_contact_m = vehicle_contact_point(self.data, self._geoms)  # the first touch, or None
        return self._state(self.first_contact_m is not None)

    def envelope(self, accel_mps2: np.ndarray) -> np.ndarray:
        """``accel_mps2`` (3,) held to the airframe's envelope (``control.thrust_envelope``): the
        rotors' thrust less the moment headroom the mixer keeps, the controller's tilt and lift."""
        c = self.cfg
        f_max = len(c.rotor_xy_m) * (c.thrust_max_n - c.rotor_idle_n) / c.mass_kg
        return thrust_envelope(accel_mps2, c.gravity_mps2, f_max, c.gains.min_lift_g, c.gains.max_tilt_rad)

    # -- one planner period --------------------------------------------------------------------
    def _control(self, x_ref: np.ndarray, v_ref: np.ndarray, a_ff: np.ndarray) -> np.ndarray:
        """Rotor thrust commands (4,) N for the current MuJoCo state and the reference."""
        x, _, v, w = self._pose()
        rot = self.data.xmat[self.body_id].reshape(3, 3)
        c = self.cfg
        a_int = None
        if c.gains.k_i_per_s3 > 0:
            self._a_int = a_int = integral_step(self._a_int, x - x_ref, c.physics_dt_s, c.gains)
        thrust, moment, _ = geometric_control(rot, w, x - x_ref, v - v_ref, a_ff, c.mass_kg, self._inertia,
                                              c.gravity_mps2, c.gains, c.yaw_rad, a_int)
        return mix(self._b_inv, thrust, moment, c.thrust_min_n, c.thrust_max_n, c.rotor_idle_n)

    def step(self, accel_mps2: np.ndarray) -> VehicleState:
        """Track one planner period of the commanded world acceleration (3,) m/s^2.

        Per substep: control on the current state -> ``mj_step2`` (actuation, contacts' forces,
        integration) -> ``mj_step1`` (new poses and contacts), so ``data`` always matches the state.
        """
        a1 = as_command(accel_mps2)
        if self.cfg.accel_envelope:
            a1 = self.envelope(a1)
        a_mean = 0.5 * (self._a_prev + a1)
        a_ff = a_mean + (self.cfg.ff_lead_s / self.dt_s) * (a_mean - self._a_mean_prev)
        x0, v0, h = self._x_ref, self._v_ref, self.cfg.physics_dt_s
        collided = False
        for k in range(self.n_substeps):
            x_ref, v_ref = trapezoid_at(x0, v0, a_mean, k * h)
            f = self._control(x_ref, v_ref, a_ff)
            self.data.ctrl[:] = f
            self.last_rotor_thrust_n = f
            self.data.xfrc_applied[self.body_id, :3] = self._aero_force()
            mujoco.mj_step2(self.model, self.data)
            mujoco.mj_step1(self.model, self.data)
            if not collided and vehicle_in_contact(self.data, self._geoms):
                collided = True
                if self.first_contact_m is None:
                    self.first_contact_m = vehicle_contact_point(self.data, self._geoms)
        self._x_ref, self._v_ref = trapezoid_at(x0, v0, a_mean, self.dt_s)
        self._a_prev, self._a_mean_prev = a1.copy(), a_mean
        self._t += self.dt_s
        self.wind.advance(self.dt_s)
        return self._state(collided)
