"""Geometric tracking control on SE(3) (Lee, Leok, McClamroch, CDC 2010), as pure functions.

Conventions: world frame z *up* (the paper writes z down, which flips the sign of the gravity term
only), ``R`` (3, 3) body -> world, ``omega`` (3,) body-frame angular velocity (rad/s). Errors follow
Lee: ``e_x = x - x_d``, ``e_v = v - v_d``; hence ``F = m (a_ff + g e3) - k_x e_x - k_v e_v`` (the
brief's "``+ k_x e_x``" with ``e_x = x_d - x``).

Gains are given per unit mass / inertia (``F = m (...)``, ``M = J (...)``): they read as natural
frequencies, ``k_x = w_n^2``, ``k_v = 2 zeta w_n``, independently of the airframe. Lee's matrix
gains are ``m k_x`` and ``J k_R``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.configtree import later

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ControllerGains:
    """Per-unit-mass position gains, per-unit-inertia attitude gains (body x, y, z), tilt limit.

    Tuned in closed loop on the X2 airframe (hover, 1 m/s^2 step, random +-5 m/s^2 commands):
    position w_n = 4 rad/s, zeta = 1 (k_x = 16: Lee et al.'s 16 per kg); roll/pitch w_n = 15 rad/s,
    zeta = 1, which keeps the rate-loop crossover (~k_Omega = 30 rad/s) under the rotor-lag pole
    1/tau (50 rad/s at 0.02 s) -- at w_n >= 20 random +-5 m/s^2 commands drive the rotors into
    saturation cycles; yaw w_n = 8 rad/s, zeta = 0.8, as rotor drag (0.0201 N m/N) gives ~10x less
    yaw than roll authority. The tilt cap keeps a large position error from asking for a flip.

    ``k_i_per_s3`` (twenty-fourth session; 0 = none, every recorded hash stands) adds integral
    action on the position error, ``- k_i integral(e_x) dt``, which removes the steady offset a
    constant disturbance leaves (drag, the mean wind: ``F_d / (m k_x)`` without it). With k_x 16 and
    k_v 8 the closed loop ``s^3 + 8 s^2 + 16 s + k_i`` is stable for k_i < 128; at 8 its poles are
    real (-5.2, -2.0, -0.76 1/s), so the integral settles in about 1.3 s without overshoot. Its
    acceleration is held to ``max_integral_mps2`` (anti-windup).
    """

    k_x_per_s2: float = 16.0
    k_v_per_s: float = 8.0
    k_r_per_s2: tuple[float, float, float] = (225.0, 225.0, 64.0)
    k_omega_per_s: tuple[float, float, float] = (30.0, 30.0, 12.8)
    max_tilt_rad: float = 1.2217       # 70 deg cap on the desired thrust direction
    min_lift_g: float = 0.1            # desired vertical force >= this x m g (never ask to invert)
    k_i_per_s3: float = later(0.0)     # integral action on e_x (class doc); 0 = none
    max_integral_mps2: float = later(2.0)  # the integral term's cap (anti-windup), m/s^2


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for two (3,) vectors (``np.cross`` costs ~10x more on 3-vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def hat(v: np.ndarray) -> np.ndarray:
    """Skew matrix (3, 3) of ``v`` (3,): ``hat(v) @ u = v x u``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def vee(s: np.ndarray) -> np.ndarray:
    """Inverse of ``hat`` for a skew matrix (3, 3) -> (3,)."""
    return np.array([s[2, 1], s[0, 2], s[1, 0]])


def desired_force(mass_kg: float, gravity_mps2: float, a_ff_mps2: np.ndarray, e_x_m: np.ndarray,
                  e_v_mps: np.ndarray, gains: ControllerGains,
                  a_int_mps2: np.ndarray | None = None) -> np.ndarray:
    """World-frame desired force (3,) N: ``m (a_ff + g e3 - k_x e_x - k_v e_v + a_int)``, ``a_int``
    (3,) the integral term (``integral_step``; None: none)."""
    a = a_ff_mps2 + gravity_mps2 * E3 - gains.k_x_per_s2 * e_x_m - gains.k_v_per_s * e_v_mps
    return mass_kg * (a if a_int_mps2 is None else a + a_int_mps2)


def integral_step(a_int_mps2: np.ndarray, e_x_m: np.ndarray, dt_s: float,
                  gains: ControllerGains) -> np.ndarray:
    """The integral term (3,) m/s^2 after ``dt_s`` more of position error ``e_x_m`` (3,):
    ``a_int - k_i e_x dt``, its norm held to ``gains.max_integral_mps2``."""
    a = a_int_mps2 - gains.k_i_per_s3 * dt_s * e_x_m
    n = _norm(a)
    return a * (gains.max_integral_mps2 / n) if n > gains.max_integral_mps2 else a


def limit_tilt(force_n: np.ndarray, min_lift_n: float, max_tilt_rad: float) -> np.ndarray:
    """``force_n`` (3,) with its vertical part >= ``min_lift_n`` and its tilt from +z <= the cap.

    Large position errors can make Lee's desired force point sideways or down, and the attitude
    loop would then flip the vehicle; the horizontal part is scaled down instead, keeping its
    direction.
    """
    fz = max(float(force_n[2]), min_lift_n)
    h = math.hypot(float(force_n[0]), float(force_n[1]))
    h_max = fz * math.tan(max_tilt_rad)
    scale = h_max / h if h > h_max else 1.0
    return np.array([force_n[0] * scale, force_n[1] * scale, fz])


def thrust_envelope(accel_mps2: np.ndarray, gravity_mps2: float, max_specific_thrust_mps2: float,
                    min_lift_g: float, max_tilt_rad: float) -> np.ndarray:
    """The commanded acceleration (3,) m/s^2 (world, z up) moved into what the airframe can fly.

    The specific thrust ``f = a + g e3`` the command needs is held to the controller's own limits
    (``limit_tilt``: vertical part >= ``min_lift_g`` g, tilt <= ``max_tilt_rad``) and to the rotors'
    ``max_specific_thrust_mps2`` (scaled along its direction); returns ``f - g e3``. Inside the
    envelope the command passes unchanged.
    """
    f = limit_tilt(np.asarray(accel_mps2, float) + gravity_mps2 * E3, min_lift_g * gravity_mps2, max_tilt_rad)
    norm = _norm(f)
    if norm > max_specific_thrust_mps2:
        f = f * (max_specific_thrust_mps2 / norm)
    return f - gravity_mps2 * E3


def desired_attitude(force_n: np.ndarray, yaw_rad: float = 0.0) -> np.ndarray:
    """``R_d`` (3, 3) whose body z is along ``force_n`` (3,), heading ``yaw_rad`` (Lee, eq. 12).

    ``b1_c = (cos yaw, sin yaw, 0)``; ``b2_d = b3_d x b1_c / |.|``; ``b1_d = b2_d x b3_d``. A zero
    force keeps the body level; a force along ``b1_c`` takes ``b2_d`` from the heading alone.
    """
    norm = _norm(force_n)
    b3 = force_n / norm if norm > 1e-9 else E3
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    b2 = cross(b3, np.array([c, s, 0.0]))
    n2 = _norm(b2)
    b2 = b2 / n2 if n2 > 1e-9 else np.array([-s, c, 0.0])
    return np.array([cross(b2, b3), b2, b3]).T


def attitude_errors(rot: np.ndarray, rot_d: np.ndarray, omega_radps: np.ndarray,
                    omega_d_radps: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``e_R = 1/2 vee(R_d^T R - R^T R_d)`` and ``e_Omega = Omega - R^T R_d Omega_d``, both (3,) body."""
    m = rot_d.T @ rot  # R^T R_d = m^T
    e_r = 0.5 * vee(m - m.T)
    if omega_d_radps is None:
        return e_r, omega_radps.copy()
    return e_r, omega_radps - rot.T @ rot_d @ omega_d_radps


def desired_moment(e_r: np.ndarray, e_omega: np.ndarray, omega_radps: np.ndarray, inertia_kgm2: np.ndarray,
                   gains: ControllerGains) -> np.ndarray:
    """Body moment (3,) N m: ``J (-k_R e_R - k_Omega e_Omega) + Omega x J Omega`` (Lee eq. 16).

    ``inertia_kgm2`` (3,) is the principal (diagonal) inertia. The ``Omega_d``-derivative terms of
    eq. 16 are dropped (``Omega_d = 0``): the planner gives no jerk to build them from.
    """
    ang = -np.asarray(gains.k_r_per_s2) * e_r - np.asarray(gains.k_omega_per_s) * e_omega
    return inertia_kgm2 * ang + cross(omega_radps, inertia_kgm2 * omega_radps)


def allocation_matrix(rotor_xy_m: np.ndarray, yaw_coeff_m: np.ndarray) -> np.ndarray:
    """``B`` (4, 4) with ``[thrust, Mx, My, Mz] = B f`` for rotor thrusts ``f`` (4,) N along body z.

    ``rotor_xy_m`` (4, 2) body-frame rotor positions; ``yaw_coeff_m`` (4,) reaction torque per
    newton of thrust, signed (MuJoCo's site-actuator ``gear[5]``). ``Mx = y f``, ``My = -x f``.
    """
    xy = np.asarray(rotor_xy_m, float)
    return np.vstack([np.ones(4), xy[:, 1], -xy[:, 0], np.asarray(yaw_coeff_m, float)])


def _max_scale(f0: np.ndarray, d: np.ndarray, lo: float, hi: float) -> float:
    """Largest ``s`` in [0, 1] keeping ``f0 + s d`` (4,) inside ``[lo, hi]`` (``f0`` already inside)."""
    room = np.where(d > 0.0, hi - f0, lo - f0)
    with np.errstate(divide="ignore", invalid="ignore"):
        limits = np.where(np.abs(d) > 1e-12, room / d, np.inf)
    return float(min(max(limits.min(), 0.0), 1.0))


def mix(b_inv: np.ndarray, thrust_n: float, moment_nm: np.ndarray, f_min_n: float, f_max_n: float,
        idle_n: float = 0.0) -> np.ndarray:
    """Rotor thrusts (4,) N solving ``B f = [thrust, M]`` (``b_inv = B^-1``) within the limits.

    Where the exact solution leaves ``[f_min_n, f_max_n]`` the demand is desaturated by priority
    (thrust, then roll/pitch, then yaw): the collective is clipped to ``[4 (f_min + idle),
    4 (f_max - idle)]`` so every rotor keeps ``idle_n`` of moment authority, the roll/pitch moment
    is scaled as a whole (its direction kept) to fit around it, then yaw is scaled into what
    remains; a final clip guards rounding. Plain clipping (the brief's mixer) couples the axes under
    saturation; giving roll/pitch priority over thrust ("air mode") pumps the collective up.
    """
    exact = b_inv @ np.array([thrust_n, moment_nm[0], moment_nm[1], moment_nm[2]])
    if exact.min() >= f_min_n and exact.max() <= f_max_n:
        return exact
    lo, hi = f_min_n + idle_n, f_max_n - idle_n
    f = np.clip(b_inv[:, 0] * thrust_n, lo, hi)
    f_rp = b_inv[:, 1:3] @ moment_nm[:2]
    f = f + _max_scale(f, f_rp, f_min_n, f_max_n) * f_rp
    f_yaw = b_inv[:, 3] * moment_nm[2]
    f = f + _max_scale(f, f_yaw, f_min_n, f_max_n) * f_yaw
    return np.clip(f, f_min_n, f_max_n)


def geometric_control(rot: np.ndarray, omega_radps: np.ndarray, e_x_m: np.ndarray, e_v_mps: np.ndarray,
                      a_ff_mps2: np.ndarray, mass_kg: float, inertia_kgm2: np.ndarray,
                      gravity_mps2: float, gains: ControllerGains, yaw_rad: float = 0.0,
                      a_int_mps2: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """Collective thrust (N), body moment (3,) N m and ``e_R`` (3,) for one control update.

    The desired force (with the integral term ``a_int_mps2`` (3,), if any) is tilt-limited
    (``limit_tilt``); the thrust is its projection on the current body z, ``f = F . R e3`` (Lee
    eq. 15), floored at 0 (rotors cannot pull).
    """
    force = desired_force(mass_kg, gravity_mps2, a_ff_mps2, e_x_m, e_v_mps, gains, a_int_mps2)
    force = limit_tilt(force, gains.min_lift_g * mass_kg * gravity_mps2, gains.max_tilt_rad)
    rot_d = desired_attitude(force, yaw_rad)
    e_r, e_omega = attitude_errors(rot, rot_d, omega_radps)
    thrust = max(float(force @ rot[:, 2]), 0.0)
    return thrust, desired_moment(e_r, e_omega, omega_radps, inertia_kgm2, gains), e_r
