"""The fidelity ladder (issue 14): named rungs, each one typed change of the run-config tree.

A rung is a tuple of dotted overrides of ``sim.config.RunConfig`` on top of the paper's setting;
each rung of a ladder adds one change to the rung below it, so the step from one rung to the
next prices one piece of realism. Every rung flies the same episodes (``sim.episodes``), so every
cell pairs with the paper rung episode by episode.

Values and their sources:

- body radius 0.1 m: the quadrotor's collision sphere (``QuadrotorConfig.robot_radius_m``);
- acceleration lag 0.13 s: the step response of the quadrotor's attitude loop, roll/pitch
  w_n = 15 rad/s at zeta = 1 (``ControllerGains``), is about ``2 zeta / w_n`` = 0.13 s;
- rotor lag 0.02 s: ``QuadrotorConfig.motor_tau_s`` (RotorPy's 0.5 kg Hummingbird has 0.005 s; the
  1.3 kg X2's larger rotors are slower);
- drag: RotorPy's Hummingbird rotor-drag and parasitic coefficients (``sim.vehicles.aero``);
- latency one planner period (40 ms), state noise 0.05 m and 0.05 m/s, wind 2 m/s mean with
  Ornstein-Uhlenbeck gusts of 1 m/s over 2 s: the issue's values, typical of visual-inertial
  odometry and of a light indoor/outdoor breeze;
- LiDAR: Ouster OS0-128 (+-45 deg vertical); depth camera: Intel RealSense D435 (87 x 58 deg,
  0.2-10 m), yawing with the velocity at most 45 deg/s (PX4's ``MPC_YAWRAUTO_MAX`` default);
- range noise: multiplicative sigma 0.4, the top of the paper's Table III sweep; dropouts 10 %:
  an assumption, not a measured figure; sensing at 10 Hz against the planner's 25 Hz.

Levers (issue 14 section 3) are rungs too, each on top of the full-realism rung: the body radius
in the obstacle policies (rays read clearance, ``sensor.robot_radius_m``: the 0.1 m body, or a
0.2 m margin that also covers tracking error; or, ``+body``, the obstacle policies alone read the
ranges the body's sphere can travel, ``planner.sweep``, while a network reads the sensor's);
``+predict``: the planner plans from the state its commands in flight lead to (latency
compensation, ``sim.loop.Senses.predict``); ``+envelope``: the quadrotor's reference flies the
command held to the airframe's thrust envelope (``control.thrust_envelope``); ``+marginN``: the
obstacle policies keep N cm of tracking margin beyond the body (``BodyConfig.margin_m``); ``+turnN``:
the guided goal direction turns at most N rad/s (``GoalConfig.turn_rate_max_radps``);
``+leadN``: the obstacle policies read the frame ahead along the planner's velocity by the
vehicle's acceleration lag (``BodyConfig.lead_s``); ``+integral``: the quadrotor's position loop
integrates its error (``ControllerGains.k_i_per_s3``); ``+shapeN``: the quadrotor's feed-forward
acceleration leads the command by 0.075 or 0.15 s (``QuadrotorConfig.ff_lead_s``, reference shaping);
and the learned planners' ray memory (``planner.raymemory``), for the network's input only or,
``for_obstacles``, as the view every policy of the planner reads (the baseline included). The
``levered`` group flies the quadrotor ladder again with the body levers on every step
(``LEVERED_LADDER``), pricing each piece of realism for the planner that flies it best. An
override of a planner section applies only to planners that have that section
(``planner.registry.planner_parameters``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.vehicles.aero import PARASITIC_DRAG_NSPM2, ROTOR_DRAG_NSPM

Overrides = tuple[tuple[str, object], ...]


@dataclass(frozen=True)
class Rung:
    name: str
    ladder: str          # dynamics | sensing | lever
    text: str            # what this rung changes against the one below
    overrides: Overrides


def _ladder(kind: str, steps: list[tuple[str, str, Overrides]], base: Overrides = ()) -> list[Rung]:
    """Cumulative rungs: each step's overrides are added to all before it."""
    out, acc = [], base
    for name, text, ov in steps:
        acc = acc + ov
        out.append(Rung(name, kind, text, acc))
    return out


PAPER = Rung("paper", "dynamics", "the paper: point mass, full-sphere Halton rays at 25 Hz", ())
QUAD = (("vehicle.dynamics", "quadrotor"),)
DYNAMICS = [PAPER] + _ladder("dynamics", [
    ("radius", "point mass with the 0.1 m body radius", (("vehicle.params.robot_radius_m", 0.1),)),
    ("accel_lag", "+ first-order acceleration lag 0.13 s", (("vehicle.params.accel_tau_s", 0.13),)),
])
QUAD_LADDER = _ladder("dynamics", [
    ("quad_ideal", "quadrotor (0.1 m sphere), ideal motors, no drag",
     QUAD + (("vehicle.params.motor_tau_s", 0.0),)),
    ("motor_lag", "+ rotor lag 0.02 s", (("vehicle.params.motor_tau_s", 0.02),)),
    ("drag", "+ rotor and parasitic drag (RotorPy coefficients)",
     (("vehicle.params.drag_coeff_nspm", round(ROTOR_DRAG_NSPM, 4)),
      ("vehicle.params.parasitic_drag_nspm2", PARASITIC_DRAG_NSPM2))),
    ("plan_state", "+ plans from the body's state", (("vehicle.params.plan_from", "state"),)),
    ("latency_noise", "+ 40 ms latency, state noise 0.05 m, 0.05 m/s",
     (("loop.latency_steps", 1), ("loop.state_noise.position_std_m", 0.05),
      ("loop.state_noise.velocity_std_mps", 0.05))),
    ("full", "+ wind 2 m/s, gusts 1 m/s over 2 s: full realism",
     (("vehicle.params.wind.mean_speed_mps", 2.0), ("vehicle.params.wind.gust_std_mps", 1.0),
      ("vehicle.params.wind.gust_tau_s", 2.0))),
])
FULL = QUAD_LADDER[-1].overrides
CAMERA = (("sensor.pattern", "depth_camera"), ("sensor.min_range_m", 0.2),
          ("loop.heading_rate_max_radps", round(math.radians(45.0), 6)))
SENSING = [
    Rung("lidar", "sensing", "OS0-like LiDAR band, +-45 deg, 16 x 64 rays", (("sensor.pattern", "lidar"),)),
    Rung("depth_camera", "sensing", "D435-like depth camera, 87 x 58 deg, 0.2-10 m, yawing", CAMERA),
    Rung("range_noise", "sensing", "range noise sigma 0.4 and 10 % dropouts",
         (("sensor.noise_std", 0.4), ("sensor.dropout_prob", 0.1))),
    Rung("rate_10hz", "sensing", "frames at 10 Hz (planner 25 Hz)", (("loop.sensor_rate_hz", 10.0),)),
]
MEMORY = (("planner.memory.horizon_s", 1.0),)
BODY = (("planner.body.radius_m", 0.1),)  # the quadrotor's collision sphere (planner.sweep)
PREDICT = (("loop.predict_latency", True),)  # latency compensation (sim.loop.Senses.predict)
NET = (("planner.body.for_network", True),)  # the direction source reads the swept ranges too
ENVELOPE = (("vehicle.params.accel_envelope", True),)  # the reference's command in the thrust envelope
# A tracking margin for the obstacle policies alone (``BodyConfig.margin_m``; the network keeps the
# body's 0.1 m configuration space): about one and two median tracking RMS of full realism on
# sphere_box:120 (0.026 m, the committed full+body+predict+net cells), chosen between on a tuning
# split (results/fidelity/sb120_tune/).
MARGINS_M = {"margin3": 0.03, "margin6": 0.06}
# A turn-rate limit on the guided direction (``GoalConfig.turn_rate_max_radps``, twenty-fourth
# session): a network's mode switch turns the goal policy's direction over 1.6, 0.8 or 0.4 s per
# 180 deg instead of one planner step; chosen between on the tuning split.
TURN_RATES_RADPS = {"turn2": 2.0, "turn4": 4.0, "turn8": 8.0}
# Integral action in the quadrotor's position loop (``ControllerGains.k_i_per_s3``, twenty-fourth
# session): 8 1/s^3, under the 9.5 above which two closed-loop poles turn complex with k_x 16,
# k_v 8 (class doc); one value, set from the loop's poles, not tuned on flights.
INTEGRAL = (("vehicle.params.gains.k_i_per_s3", 8.0),)
# A stiffer goal attractor (twenty-eighth session): alpha and beta of ``GoalConfig`` both 1.5 times
# rmp_dl's 10 m/s^2 and 15 1/s, so the terminal speed alpha/beta (0.67 m/s) stays and only the
# attraction against the obstacles' repulsion grows. Set from five lost body episodes of the
# committed split (which alpha 15 alone or with beta also rescued), with twice the gains beside
# it on the tuning split's point masses; flown on the tuning and confirmatory splits, and on the
# bodiless point mass too (``point+goal15``): it is a planner lever, not a body one, so the
# reference it is read against carries it as well.
# The body in the obstacle policies' near field alone (``BodyConfig.near_field_m``, thirtieth
# session): within 0.3 or 0.6 m (three and six body radii; the repulsion's length scale is 1.2 m)
# of a surface the policies read the body's swept ranges, beyond it the sensor's, so the far-field
# repulsion that forms the reactive planner's local minima stays the point robot's. Chosen between
# on the tuning split.
NEAR_FIELDS_M = {"near3": 0.3, "near6": 0.6}
GOAL_GAINS = {"goal15": ((("planner.goal.alpha", 15.0), ("planner.goal.beta", 22.5)), 1.5),
              "goal20": ((("planner.goal.alpha", 20.0), ("planner.goal.beta", 30.0)), 2.0)}


def _as(base: str) -> str:
    """How a lever rung's text names the rung it adds to (``point``: the paper's)."""
    return "the paper's point mass" if base == "point" else f"as {base}"


LEVERS = [
    Rung("point+body", "lever", "the paper's point mass; the obstacle policies keep the 0.1 m body "
         "clear (the body lever's own point-mass result)", BODY),
    Rung("full+radius", "lever", "full realism, rays read clearance to the 0.1 m body",
         FULL + (("sensor.robot_radius_m", 0.1),)),
    Rung("full+margin", "lever", "full realism, rays read clearance to a 0.2 m margin",
         FULL + (("sensor.robot_radius_m", 0.2),)),
    Rung("radius+body", "lever", "point mass, 0.1 m body; obstacle policies on its swept-sphere ranges",
         DYNAMICS[1].overrides + BODY),
    Rung("full+body", "lever", "full realism; obstacle policies on the 0.1 m body's swept-sphere ranges",
         FULL + BODY),
    Rung("full+body+predict", "lever",
         "as +body, the planner plans from the state its pending command leads to", FULL + BODY + PREDICT),
    Rung("full+body+predict+envelope", "lever", "as +predict, the reference flies the command held to "
         "the thrust envelope", FULL + BODY + PREDICT + ENVELOPE),
    Rung("point+body+net", "lever", "as point+body, the network reads the swept-sphere ranges too",
         BODY + NET),
    Rung("radius+body+net", "lever", "as radius+body, the network reads the swept-sphere ranges too",
         DYNAMICS[1].overrides + BODY + NET),
    Rung("full+body+predict+net", "lever", "as full+body+predict, the network reads the swept-sphere "
         "ranges too", FULL + BODY + PREDICT + NET),
    Rung("full+body+predict+net+envelope", "lever", "as full+body+predict+net, the reference flies the "
         "command held to the thrust envelope", FULL + BODY + PREDICT + NET + ENVELOPE),
    *[Rung(f"{base}+{tag}", "lever", f"as {base}, the obstacle policies keep a {m:.2f} m tracking "
           "margin beyond the body", ov + (("planner.body.margin_m", m),))
      for tag, m in MARGINS_M.items()
      for base, ov in (("point+body+net", BODY + NET),
                       ("full+body+predict+net", FULL + BODY + PREDICT + NET))],
    # the turn limit on the body-lever rungs without the network's body input (planners that have
    # none: the RNN, the default ensemble) and with it
    *[Rung(f"{base}+{tag}", "lever", f"as {base}, the guided direction turns at most {w:.0f} rad/s",
           ov + (("planner.goal.turn_rate_max_radps", w),))
      for tag, w in TURN_RATES_RADPS.items()
      for base, ov in (("point+body", BODY), ("full+body+predict", FULL + BODY + PREDICT),
                       ("point+body+net", BODY + NET),
                       ("full+body+predict+net", FULL + BODY + PREDICT + NET))],
    Rung("full+body+predict+net+integral", "lever", "as full+body+predict+net, the position loop "
         "integrates its error (drag and the mean wind leave no offset)",
         FULL + BODY + PREDICT + NET + INTEGRAL),
    Rung("depth_camera+memory", "lever", "depth camera with a 1 s ray memory (learned planners)",
         CAMERA + MEMORY),
    Rung("depth_camera+view", "lever", "depth camera, every policy on the binned 1 s memory",
         CAMERA + MEMORY + (("planner.memory.for_obstacles", True),)),
    Rung("depth_camera+unseen", "lever", "as +view, directions unseen for 1 s read an obstacle at 1 m",
         CAMERA + MEMORY + (("planner.memory.for_obstacles", True), ("planner.memory.unseen_m", 1.0))),
    Rung("rate_10hz+memory", "lever", "10 Hz frames re-projected by odometry (learned planners)",
         (("loop.sensor_rate_hz", 10.0),) + MEMORY),
]
# The goal-gain lever on the paper rung (``point+goalN``) and on the body-lever rungs the planners
# fly with it: each base rung's own overrides plus the gains.
_GOAL_BASES = ("point+body", "full+body+predict", "point+body+turn2", "full+body+predict+turn2",
               "point+body+net+turn2", "full+body+predict+net+turn2")
_BY_NAME = {r.name: r for r in LEVERS}
LEVERS += [Rung(f"{base}+{tag}", "lever", f"{_as(base)}, the goal attractor {scale:g} times stiffer",
                (_BY_NAME[base].overrides if base != "point" else PAPER.overrides) + gains)
           for tag, (gains, scale) in GOAL_GAINS.items() for base in ("point", *_GOAL_BASES)]
_BY_NAME = {r.name: r for r in LEVERS}
_NEAR = [Rung(f"{base}+{tag}", "lever", f"as {base}, the body only in the obstacle policies' "
              f"{m:.1f} m near field", _BY_NAME[base].overrides + (("planner.body.near_field_m", m),))
         for tag, m in NEAR_FIELDS_M.items()
         for base in (*_GOAL_BASES, "point+body+net+turn2+goal15", "full+body+predict+net+turn2+goal15")]
LEVERS += _NEAR
# ... and with the damping (braking on the closing speed) kept on the body's swept ranges everywhere
# (``BodyConfig.near_field_brakes``): in full realism the near field alone trades the point mass's
# local minima for collisions, a lagging quadrotor braking late on the point's ranges.
LEVERS += [Rung(f"{r.name}+brakes", "lever", f"as {r.name}, the damping on the body's ranges everywhere",
                r.overrides + (("planner.body.near_field_brakes", True),)) for r in _NEAR]
# ... and with a tracking margin in the near field (``BodyConfig.margin_m``, the +margin3 value):
# the sphere the near field keeps clear is the body and the quadrotor's tracking error.
LEVERS += [Rung(f"{r.name}+margin3", "lever", f"as {r.name}, a {MARGINS_M['margin3']:.2f} m tracking "
                "margin in the near field", r.overrides + (("planner.body.margin_m", MARGINS_M["margin3"]),))
           for r in _NEAR]

# The frame read from the planner's own state (``BodyConfig.reexpress``, thirty-first session): in
# full realism the obstacle policies read rays cast from the body, which lags the reference the
# planner integrates by the attitude loop, so the near field's barrier acts on a delayed position
# and in a narrow gap the body and the command swing into a growing lateral cycle (the traces of
# the thirty-first section). Re-expressed at the planner's position by the pose the frame is
# stamped with: the estimator's (``loop.frame_origin`` "estimate", the lever) or the true one
# ("true", a diagnostic bound). A point mass's frame is cast from where it plans: no change there.
FRAME_POSES = {"reexpress": "estimate", "reexpress_true": "true"}
_BY_NAME = {r.name: r for r in LEVERS}
LEVERS += [Rung(f"{base}+{tag}", "lever", f"as {base}, the frame read from the planner's state by the "
                f"{'estimated' if pose == 'estimate' else 'true (diagnostic)'} pose",
                _BY_NAME[base].overrides + (("planner.body.reexpress", True), ("loop.frame_origin", pose)))
           for tag, pose in FRAME_POSES.items()
           for base in ("full+body+predict+near6", "full+body+predict+net+turn2+near6")]

# A lead over the vehicle's acceleration lag in the obstacle policies (``BodyConfig.lead_s``,
# thirty-second session): the frame's ranges read that long ahead along the planner's velocity, a
# phase lead against the lag cycle the thirty-first section traced (the barrier pushing on a body that
# answers about 0.15 s late). 0.15 s is that lag: the attitude loop's 0.13 s (above) and the rotors'
# 0.02 s; half of it beside. Both written down before any was flown; chosen between on the tuning
# split. A point mass answers at once: its lead is 0, so the point-mass rungs stand as flown.
LEADS_S = {"lead8": 0.075, "lead15": 0.15}
_BY_NAME = {r.name: r for r in LEVERS}
LEVERS += [Rung(f"{base}+{tag}", "lever", f"as {base}, the obstacle policies read {lead:.3f} s ahead "
                "along the planner's velocity", _BY_NAME[base].overrides + (("planner.body.lead_s", lead),))
           for tag, lead in LEADS_S.items()
           for base in ("full+body+predict+near6", "full+body+predict+net+turn2+near6")]

# Reference shaping for the rotors' and the attitude loop's lag (``QuadrotorConfig.ff_lead_s``,
# thirty-fourth session; issue 14 section 3's "reference shaping for the motor lag"): the
# controller's feed-forward acceleration leads the planner's command by a first-order lead, so the
# thrust turns to a new command about that much sooner; the reference's position and velocity,
# and so the planner, are unchanged. The same two values as the lead above, the vehicle's lag and
# half of it, written down before any cell was flown; chosen between on the tuning split. A point
# mass has no feed-forward: its rungs stand as flown.
# Both values are flown on the two near-field rungs; the adopted one (shape8) also on the scans'
# full-realism rungs without the near field (the baseline's and the default planner's, twenty-sixth
# and twenty-ninth sessions).
SHAPES_S = {"shape8": 0.075, "shape15": 0.15}
_SHAPED = [(base, tag) for tag in SHAPES_S
           for base in ("full+body+predict+near6", "full+body+predict+net+turn2+near6")]
_SHAPED += [(base, "shape8") for base in ("full+body+predict", "full+body+predict+net+turn2")]
_BY_NAME = {r.name: r for r in LEVERS}
LEVERS += [Rung(f"{base}+{tag}", "lever", f"as {base}, the feed-forward acceleration leads by "
                f"{SHAPES_S[tag]:.3f} s",
                _BY_NAME[base].overrides + (("vehicle.params.ff_lead_s", SHAPES_S[tag]),))
           for base, tag in _SHAPED]

# The quadrotor ladder again with the best planner's levers (body, network on its configuration
# space, and latency compensation once there is latency): what each step of realism costs the
# levered planner (twenty-second session; full+body+predict+net is its top).
def _levered(rung: Rung) -> Rung:
    """``rung`` with the body levers, latency compensation where it has latency."""
    delayed = any(key == "loop.latency_steps" for key, _ in rung.overrides)
    name = f"{rung.name}+body{'+predict' if delayed else ''}+net"
    return Rung(name, "lever", f"{rung.text}; with the body levers",
                rung.overrides + BODY + (PREDICT if delayed else ()) + NET)


LEVERED_LADDER = [_levered(r) for r in QUAD_LADDER[:-1]]  # the top, full+body+predict+net, is in LEVERS
RUNGS = {r.name: r for r in DYNAMICS + QUAD_LADDER + SENSING + LEVERS + LEVERED_LADDER}
GROUPS = {"dynamics": [r.name for r in DYNAMICS + QUAD_LADDER],
          "sensing": ["paper"] + [r.name for r in SENSING],
          "levers": ["paper", "full"] + [r.name for r in LEVERS],
          "levered": ["paper", "point+body+net", *[r.name for r in LEVERED_LADDER],
                      "full+body+predict+net"],
          "scan": ["paper", "full", "full+radius", "depth_camera"]}  # for scans (5-40 s per episode)


def select_rungs(spec: str) -> list[Rung]:
    """Rungs named by ``spec``: ``all``, a group (``GROUPS``) or comma-separated names/groups."""
    names: list[str] = []
    for part in (p.strip() for p in spec.split(",") if p.strip()):
        group = list(RUNGS) if part == "all" else GROUPS.get(part, [part])
        names += [n for n in group if n not in names]
    if unknown := [n for n in names if n not in RUNGS]:
        raise KeyError(f"unknown rung {unknown[0]!r}; rungs: {', '.join(RUNGS)}; groups: all, "
                       f"{', '.join(GROUPS)}")
    return [RUNGS[n] for n in names]
