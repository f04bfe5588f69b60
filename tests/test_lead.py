"""A lead over the vehicle's acceleration lag in the obstacle policies (``BodyConfig.lead_s``,
``planner.sweep.led_ranges``; issue 14, thirty-second session): hand-solved shifts, the push
against an analytic plane bracketed by the present and the point the lead predicts, and the rungs."""

from __future__ import annotations

import numpy as np
import pytest

from planner.base import Observation
from planner.reactive import RmpPlanner, StraightLineDirection
from planner.sweep import BodyConfig, led_ranges
from scenes.halton import halton_directions
from sim.config import resolve_config
from sim.eval.rungs import LEADS_S, RUNGS, SHAPES_S
from tests.test_sweep import MISS
from tests.test_sweep import _wall as _floor  # ranges from a point that far above a plane

CUTOFF_M = 2.4  # the obstacle policy's radius r (ObstacleConfig.radius_m)


def test_led_ranges_hand_solved():
    """Descending at 1 m/s with a 0.1 s lead: the floor's head-on range falls by 0.1 m, the
    ceiling's grows by it, a side wall's stays; held to [0, cutoff]; a range at the cutoff (a miss
    for the policy) and a NaN stay; lead 0 returns the ranges themselves; lanes read their own."""
    dirs = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0],
                     [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    d = np.array([0.5, 0.5, 0.7, 0.05, 2.35, CUTOFF_M, np.nan])
    v = np.array([0.0, 0.0, -1.0])
    got = led_ranges(dirs, d, v, 0.1, CUTOFF_M)
    np.testing.assert_allclose(got[:6], [0.4, 0.6, 0.7, 0.0, CUTOFF_M, CUTOFF_M])
    assert np.isnan(got[6])
    assert led_ranges(dirs, d, v, 0.0, CUTOFF_M) is d
    lanes = led_ranges(dirs, np.stack([d, d]), np.stack([v, -v]), 0.1, CUTOFF_M)
    np.testing.assert_array_equal(lanes[0], got)
    np.testing.assert_allclose(lanes[1][:3], [0.6, 0.4, 0.7])
    with pytest.raises(ValueError, match="lead_s"):
        BodyConfig(0.1, lead_s=-0.1)


def _push(lead_s: float, clearance_m: float, velocity_mps) -> float:
    """The obstacle term's upward acceleration (m/s²) from a floor ``clearance_m`` below, moving
    at ``velocity_mps`` (3,), for a point robot with ``lead_s``."""
    dirs = halton_directions(1024)
    planner = RmpPlanner("baseline", StraightLineDirection(), body=BodyConfig(lead_s=lead_s))
    planner.reset(None, np.array([5.0, 0.0, 0.0]))
    obs = Observation(np.zeros(3), np.asarray(velocity_mps, float), dirs, _floor(dirs, clearance_m), MISS)
    return float(planner.step(obs).terms[0].f[2])


def test_lead_pushes_between_the_present_and_the_predicted_point():
    """Closing on a floor 0.5 m below at 1 m/s with a 0.15 s lead, a ray at angle θ to the normal
    reads D/cos θ - τu cos θ: between the present's D/cos θ and the predicted point's
    (D - τu)/cos θ (analytic), exact head-on. So the push lies strictly between the present
    planner's and that of a planner 0.15 m lower at the same speed; at rest the lead changes
    nothing, and receding it pushes less than the present."""
    down, tau = [0.0, 0.0, -1.0], 0.15
    present, led, ahead = _push(0.0, 0.5, down), _push(tau, 0.5, down), _push(0.0, 0.5 - tau, down)
    assert present < led < ahead
    assert led > 1.02 * present
    assert _push(tau, 0.5, [0.0, 0.0, 0.0]) == _push(0.0, 0.5, [0.0, 0.0, 0.0])
    assert _push(tau, 0.5, [0.0, 0.0, 1.0]) < _push(0.0, 0.5, [0.0, 0.0, 1.0])


@pytest.mark.parametrize(("values", "key"), [(LEADS_S, "planner.body.lead_s"),
                                             (SHAPES_S, "vehicle.params.ff_lead_s")], ids=["lead", "shape"])
def test_lever_rungs_add_their_value_to_the_near_field_rungs(values, key):
    """Each lead rung (and each reference-shaping rung, ``tests/test_shape.py``) is its near-field
    rung plus its one value under ``key`` (the hash changes); the near-field rung itself has 0
    there, and no point-mass rung sets it."""
    def value(cfg):
        node = cfg
        for part in key.split("."):
            node = getattr(node, part)
        return node

    for base in ("full+body+predict+near6", "full+body+predict+net+turn2+near6"):
        plain = resolve_config([("planner.name", "baseline"), *RUNGS[base].overrides])
        assert value(plain) == 0.0
        for tag, v in values.items():
            cfg = resolve_config([("planner.name", "baseline"), *RUNGS[f"{base}+{tag}"].overrides])
            assert value(cfg) == v and cfg.vehicle.dynamics == "quadrotor"
            assert cfg.planner.body.near_field_m == plain.planner.body.near_field_m == 0.6
            assert cfg.identity_hash() != plain.identity_hash()
    assert all(dict(r.overrides).get(key, 0.0) == 0.0 for r in RUNGS.values()
               if dict(r.overrides).get("vehicle.dynamics", "pointmass") == "pointmass")
