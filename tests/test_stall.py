"""Mode selection re-opened at a stall (``planner.decoding.StallConfig``, the ``*_stall`` planners):
hand-solved block counts, the rule that a blocked mode yields only to modes selection considers,
and the decoder leaving a mode that makes no progress."""

from __future__ import annotations

import numpy as np
import pytest

from planner.decoding import (
    DEFAULT_STALL,
    STALL,
    STALL_HOLD,
    TRAIL,
    DecodeConfig,
    ModeDecoder,
    StallConfig,
    block_counts,
    followed_mode,
    select_mode,
    unblocked_score,
)

COS45 = np.cos(np.radians(45.0))


def test_block_counts_hold_near_where_they_were_recorded_and_along_their_direction():
    modes = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0]])
    d30 = [np.cos(np.radians(30)), np.sin(np.radians(30)), 0]           # 30° from +x, 60° from +y
    blocks = np.array([[0.5, 0, 0, 1, 0, 0],      # 0.5 m away, along +x
                       [0, 0.9, 0, *d30],         # 0.9 m away: +x only (within 45°)
                       [3.0, 0, 0, 0, 1, 0],      # 3 m away: counts for none
                       [0, 0, 0, 0, -1, 0]])      # here, along -y: no mode within 45°
    np.testing.assert_array_equal(block_counts(modes, blocks, np.zeros(3), 1.0, COS45), [2, 0, 0])
    np.testing.assert_array_equal(block_counts(modes, blocks[:0], np.zeros(3), 1.0, COS45), [0, 0, 0])


def test_a_blocked_mode_yields_only_to_modes_that_count():
    score, mass = np.array([0.6, 0.3, 0.02]), np.array([0.6, 0.3, 0.1])
    # the heaviest is blocked, the second is not: only the second keeps its score
    np.testing.assert_array_equal(unblocked_score(score, mass, np.array([1.0, 0, 0]), 0.05), [0, 0.3, 0.02])
    # both real modes blocked, the third below min_mode_mass is free: it does not take over
    np.testing.assert_array_equal(unblocked_score(score, np.array([0.6, 0.38, 0.02]), np.array([1.0, 1, 0]),
                                                  0.05), [0.6, 0.3, 0])
    # every mode as blocked: the scores stand
    np.testing.assert_array_equal(unblocked_score(score, mass, np.array([2.0, 2, 2]), 0.05), score)


def _two_modes(heavier_x: float = 2.0):
    """+x with ``heavier_x`` times the mass of -x (two directions each), within the switch margin 3."""
    dirs = np.array([[1.0, 0, 0], [np.cos(0.1), np.sin(0.1), 0], [-1.0, 0, 0], [-np.cos(0.1), -np.sin(0.1), 0]])
    p = np.array([heavier_x, heavier_x, 1.0, 1.0])
    return dirs, p / p.sum()


def test_a_stall_leaves_the_followed_mode_and_progress_does_not():
    dirs, probs = _two_modes()
    cfg = DecodeConfig(mode="modes", top_k=4)
    stall = StallConfig(window_steps=5, min_progress_m=0.5, radius_m=1.0)
    plain, stuck = ModeDecoder(cfg, dirs), ModeDecoder(cfg, dirs, stall=stall)
    with pytest.raises(ValueError, match="position"):
        stuck.decode(probs)
    here = np.zeros(3)
    chosen = [stuck.decode(probs, here) for _ in range(8)]
    # calls 1-5 follow +x; the 6th closes a 5-call window without progress: -x from then on
    assert [c.direction[0] > 0 for c in chosen] == [True] * 5 + [False] * 3
    assert [c.stalled for c in chosen] == [False] * 5 + [True] + [False] * 2
    assert plain.decode(probs, here).direction[0] > 0
    stuck.reset()                                            # a new episode forgets the blocks
    moving = [stuck.decode(probs, np.array([0.2 * i, 0, 0])) for i in range(12)]  # 1 m per 5 calls
    assert all(c.direction[0] > 0 and not c.stalled for c in moving)


def test_stall_config_checks_and_planner_identity():
    from planner.registry import make_planner
    from sim.config import resolve_config
    for bad in ({"window_steps": -1}, {"window_steps": 2.5}, {"window_steps": True},
                {"min_progress_m": float("nan")}, {"radius_m": -1.0}):
        with pytest.raises(ValueError, match="StallConfig"):
            StallConfig(**bad)
    src = make_planner("ffn_ens_stall").direction_source
    assert (src.stall_cfg, src.trail_cfg, src._modes.stall) == (STALL, TRAIL, STALL)
    assert make_planner("ffn_ens_trail").direction_source.stall_cfg == DEFAULT_STALL

    def ident(name, sets=()):
        return resolve_config([("planner.name", name), *sets]).identity()["planner"]
    assert "stall" not in ident("ffn_ens_trail")          # no stall: the recorded hashes stand
    assert ident("ffn_stall")["stall"]["window_steps"] == STALL.window_steps
    assert ident("ffn_stall", [("planner.stall.radius_m", "2")])["stall"]["radius_m"] == 2.0


def test_a_position_array_reused_by_the_caller_is_not_a_stall():
    """The decoder keeps its own copy of each position: a caller that moves one array in place
    (1 m per 5 calls) is making progress, not stalling."""
    dirs, probs = _two_modes()
    stuck = ModeDecoder(DecodeConfig(mode="modes", top_k=4), dirs,
                        stall=StallConfig(window_steps=5, min_progress_m=0.5))
    pos = np.zeros(3)
    for _ in range(12):
        pos += [0.2, 0.0, 0.0]
        assert not stuck.decode(probs, pos).stalled


def test_followed_mode_is_the_nearest_within_the_keep_angle_whatever_its_mass():
    modes = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0]])
    d30 = np.array([np.cos(np.radians(30)), np.sin(np.radians(30)), 0])
    assert followed_mode(modes, d30, COS45) == 0             # 30° from +x, 60° from +y
    assert followed_mode(modes, np.array([0, 0, 1.0]), COS45) == -1   # 90° from every mode
    assert followed_mode(modes, np.zeros(3), COS45) == -1    # the first step follows nothing


def test_a_held_mode_below_the_floor_stays_a_candidate():
    """The doorway of the twelfth session's trace: the followed mode (+y) fell to 0.03 of the mass,
    the heaviest (+x, 0.97) is blocked. Without the hold +y is not considered, so the block yields
    to nothing and +x is chosen; held, +y keeps the blocked +x off and is kept."""
    modes, mass, blocks = np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([0.97, 0.03]), np.array([1.0, 0])
    prev = np.array([0, 1.0, 0])
    plain = unblocked_score(mass, mass, blocks, 0.05)
    assert select_mode(modes, plain, prev, COS45, 3.0, 0.05) == (0, True, 1)
    held = unblocked_score(mass, mass, blocks, 0.05, hold=1)
    np.testing.assert_array_equal(held, [0.0, 0.03])
    assert select_mode(modes, held, prev, COS45, 3.0, 0.05, 1) == (1, False, 1)
    # unblocked, a held light mode still yields to a heaviest with more than 3x its mass
    assert select_mode(modes, mass, prev, COS45, 3.0, 0.05, 1) == (0, True, 2)


def test_the_hold_decoder_keeps_a_light_mode_past_a_blocked_heavy_one():
    """Decoder level: +x heavy and -x light, stalled at one place. The stall planner leaves +x for
    -x at the stall, and when -x falls below the floor goes back to the blocked +x; the hold
    planner stays on -x."""
    dirs, _ = _two_modes()
    even, light = np.array([2.0, 2.0, 1.0, 1.0]), np.array([2.0, 2.0, 0.04, 0.04])
    cfg, here = DecodeConfig(mode="modes", top_k=4), np.zeros(3)
    stall = StallConfig(window_steps=5, min_progress_m=0.5)
    hold = StallConfig(window_steps=5, min_progress_m=0.5, hold_followed=True)
    for cfg_stall, back_to_x in ((stall, True), (hold, False)):
        dec = ModeDecoder(cfg, dirs, stall=cfg_stall)
        first = [dec.decode(even / even.sum(), here) for _ in range(6)]   # the 6th call: a stall, -x
        assert first[-1].stalled and first[-1].direction[0] < 0
        after = dec.decode(light / light.sum(), here)                   # -x at 0.02 of the mass
        assert (after.direction[0] > 0) == back_to_x


def test_hold_config_identity():
    from planner.base import later_field
    from sim.config import resolve_config
    from sim.configtree import later
    assert later_field(False).metadata == later(False).metadata   # the planner side of one marker
    with pytest.raises(ValueError, match="hold_followed"):
        StallConfig(hold_followed=1)

    def ident(name):
        return resolve_config([("planner.name", name)]).identity()["planner"]
    assert "hold_followed" not in ident("ffn_ens_stall")["stall"]   # off: the recorded hashes stand
    assert ident("ffn_ens_hold")["stall"]["hold_followed"] is True
    assert ident("ffn_ens_hold")["stall"]["window_steps"] == STALL_HOLD.window_steps
    for one_net in ("ffn_hold", "ffn_body64_hold"):   # the default's decoding on one net
        assert ident(one_net)["stall"] == ident("ffn_ens_hold")["stall"]
        assert ident(one_net)["trail"] == ident("ffn_ens_hold")["trail"]
