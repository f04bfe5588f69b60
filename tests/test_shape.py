"""Reference shaping for the vehicle's lag (``QuadrotorConfig.ff_lead_s``; issue 14, thirty-fourth
session): the feed-forward the controller is handed, hand-solved for an acceleration step; the
reference left as the point mass's; the step tracked with less error; and the ``+shapeN`` rungs."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.constants import PLANNER_DT_S
from scenes.scene import load_scene
from sim.vehicles import PointMass, Quadrotor, QuadrotorConfig

CENTER = np.array([5.0, 5.0, 5.0])
STEP = [np.array([1.0, 0.0, 0.0])] * 25 + [np.zeros(3)] * 25  # 1 m/s^2 along x for 1 s, then 0


@pytest.fixture(scope="module")
def empty():
    return load_scene("sphere_box:0:0")  # the 10 m cube, boundary walls only


def _fly(scene, lead_s: float, commands) -> tuple[list, list, list]:
    """Fly ``commands`` from hover at CENTER; per period the feed-forward the controller got (3,),
    the reference position at its first substep (3,) and the body's tracking error (m)."""
    quad = Quadrotor(scene, QuadrotorConfig(ff_lead_s=lead_s))
    quad.reset(CENTER)
    calls, control = [], quad._control

    def spy(x_ref, v_ref, a_ff):
        calls.append((x_ref.copy(), a_ff.copy()))
        return control(x_ref, v_ref, a_ff)

    quad._control = spy
    errors = [quad.step(a).tracking_error_m for a in commands]
    firsts = calls[::quad.n_substeps]  # each period's first substep
    return [a for _, a in firsts], [x for x, _ in firsts], errors


def test_feed_forward_leads_by_the_change_of_the_mean_command(empty):
    """From hover, a 1 m/s^2 step: the trapezoid's mean is 0.5 then 1 m/s^2; with a 0.075 s lead
    (1.875 periods of 40 ms) the feed-forward is 0.5 + 1.875 * 0.5, then 1 + 1.875 * 0.5, then 1;
    with none it is the mean itself. Within a period it is constant."""
    assert PLANNER_DT_S == pytest.approx(0.04)
    led, _, _ = _fly(empty, 0.075, STEP[:4])
    plain, _, _ = _fly(empty, 0.0, STEP[:4])
    np.testing.assert_allclose([a[0] for a in led], [1.4375, 1.9375, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose([a[0] for a in plain], [0.5, 1.0, 1.0, 1.0], atol=1e-12)
    assert all(np.all(a[1:] == 0.0) for a in led)


def test_reference_stays_the_point_mass_trajectory(empty):
    """The lead shapes only the feed-forward: the tracked reference is the point mass's trajectory
    under the same commands, to rounding, with or without it."""
    pm = PointMass(empty)
    starts = [pm.reset(CENTER).position_m.copy()] + [pm.step(a).position_m.copy() for a in STEP[:-1]]
    _, refs, _ = _fly(empty, 0.15, STEP)
    np.testing.assert_allclose(refs, starts, atol=1e-12)


def test_lead_tracks_the_step_more_closely(empty):
    """The attitude loop turns the thrust to a new command about 0.13 s late, so the body falls
    behind the step's reference (largest error 0.019 m, RMS 0.010 m, as recorded); a 0.075 s lead
    about halves both, 0.15 s shrinks them further."""
    errors = {lead: np.asarray(_fly(empty, lead, STEP)[2]) for lead in (0.0, 0.075, 0.15)}
    worst = {lead: e.max() for lead, e in errors.items()}
    rms = {lead: float(np.sqrt(np.mean(e ** 2))) for lead, e in errors.items()}
    assert 0.01 < worst[0.0] < 0.05
    assert worst[0.15] < worst[0.075] < 0.7 * worst[0.0]
    assert rms[0.15] < rms[0.075] < 0.7 * rms[0.0]


def test_negative_lead_is_refused():
    with pytest.raises(ValueError, match="ff_lead_s"):
        QuadrotorConfig(ff_lead_s=-0.01)
