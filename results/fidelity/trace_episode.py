"""Step-by-step trace of one fidelity cell's episode: what the planner saw and commanded (issue 14).

    python results/fidelity/trace_episode.py WORLD EPISODE PLANNER RUNG [KEY=VALUE ...] [--tail N]

Flies episode EPISODE of WORLD (random protocol, seed 0, 1000 steps, as every fidelity cell) with
PLANNER on RUNG (``sim.eval.rungs``) plus any extra overrides, prints its outcome, then the last N
steps (default 30): the body's ESDF clearance (m), the shortest ray the planner read (m), the
planner's and the body's speed (m/s), the tracking error (m), the commanded acceleration (m/s^2,
world frame) and the four rotor thrusts (N, quadrotor). The thirteenth session's diagnoses:
``sphere_box:120 8 baseline radius --tail 40 sensor.robot_radius_m=0.1`` (the body creeping into a
box) and ``sphere_box:120 18 baseline full+body --tail 30`` (the latency oscillation).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from sim.config import resolve_config  # noqa: E402
from sim.eval.flight import build_planner, episode_of, fly  # noqa: E402
from sim.eval.rungs import RUNGS  # noqa: E402
from sim.vehicles import make_vehicle  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("episode", type=int)
    ap.add_argument("planner")
    ap.add_argument("rung", choices=list(RUNGS))
    ap.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    ap.add_argument("--tail", type=int, default=30)
    args = ap.parse_intermixed_args()
    extra = [tuple(kv.split("=", 1)) for kv in args.overrides]
    base = [("world.spec", args.world), ("planner.name", args.planner), ("loop.max_steps", 1000)]
    cfg = resolve_config([*base, *RUNGS[args.rung].overrides, *extra])
    cfg = replace(cfg, episode=args.episode)
    episode = episode_of(cfg)
    planner = build_planner(cfg.planner)
    vehicle = make_vehicle(cfg.vehicle.dynamics, episode.scene, cfg.vehicle.params)
    steps = []
    plan, act = planner.step, vehicle.step

    def traced_plan(obs):
        out = plan(obs)
        steps.append([obs, out])
        return out

    def traced_act(accel):
        state = act(accel)
        steps[-1].append((state, np.array(getattr(vehicle, "last_rotor_thrust_n", np.zeros(4)))))
        return state

    planner.step, vehicle.step = traced_plan, traced_act
    result = fly(cfg, episode, planner=planner, vehicle=vehicle)
    print(f"{result.outcome.value} after {result.steps} steps; min clearance {result.min_clearance_m:.3f} m, "
          f"tracking RMS {result.tracking_rms_m:.3f} m")
    clearance = episode.scene.esdf(result.positions_m[1:])
    for k in range(max(0, result.steps - args.tail), result.steps):
        obs, out, (state, thrust) = steps[k]
        speeds = np.linalg.norm(obs.velocity_mps), np.linalg.norm(state.velocity_mps)
        print(f"{k:4d} esdf {clearance[k]:.3f} minray {obs.ray_distance_m.min():.3f} "
              f"v_plan {speeds[0]:.2f} v_body {speeds[1]:.2f} track {state.tracking_error_m:.3f} "
              f"a {np.round(out.accel_mps2, 1)} thrust {np.round(thrust, 1)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
