"""Baselines: TORB, impulse-shaped TORB (ZV, ZVD, EI per mode) and Ruckig."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.analysis import accelerate_part, peak_jerk, sample_times
from shaped_cmd_ros.commands import impulse
from shaped_cmd_ros.config import ShaperConfig
from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.planners.ruckig import RuckigPlanner
from shaped_cmd_ros.planners.torb import TorbPlanner
from shaped_cmd_ros.residual import move_residual

RIG = Modes([4.71, 10.3, 17.4, 20.9, 30.6], 0.0)
V, A = 0.3, 0.9


def planner(method, **kw):
    return make_planner(ShaperConfig.from_values(
        {'natural_frequencies': RIG.omega.tolist(), 'max_velocity': V, 'max_acceleration': A,
         'method': method, **kw}))


def check(move, start, goal, jerk=None):
    t = sample_times(move.duration, 1000.0)
    p, v, a = move.sample(t)
    # At t = 0 the acceleration is the right limit: the first step of the profile.
    first = move.segments[0].start_acceleration if move.segments else 0.0
    assert (p[0], v[0], a[0]) == (start, 0.0, first)
    assert (p[-1], v[-1], a[-1]) == (goal, 0.0, 0.0)
    assert np.max(np.abs(v)) <= V * (1 + 1e-12) and np.max(np.abs(a)) <= A * (1 + 1e-12)
    if jerk is not None:
        assert peak_jerk(move) <= jerk * (1 + 1e-9)


def test_torb_is_bang_coast_bang():
    move = planner('torb').plan(0.0, 1.0)
    assert move.duration == pytest.approx(1.0 / V + V / A, rel=1e-14)
    assert [s.coeffs for s in move.segments] == [(A,), (0.0,), (-A,)]
    check(move, 0.0, 1.0)
    short = planner('torb').plan(0.0, -0.04)
    assert short.duration == pytest.approx(2 * np.sqrt(0.04 / A), rel=1e-14)
    check(short, 0.0, -0.04)


@settings(max_examples=20, deadline=None)
@given(method=st.sampled_from(['torb', 'zv', 'zvd', 'ei']), start=st.floats(-1, 1),
       distance=st.floats(-2, 2).filter(lambda d: abs(d) > 1e-6))
def test_impulse_shaped_moves_end_exactly_at_the_goal(method, start, distance):
    pl = planner(method)
    move = pl.plan(start, start + distance)
    check(move, start, start + distance)
    torb = planner('torb').plan(start, start + distance)
    assert move.duration == pytest.approx(torb.duration + pl.shaper.duration, rel=1e-12)


@pytest.mark.parametrize('method, bound', [('zv', 1e-12), ('zvd', 1e-12), ('ei', 0.05)])
def test_impulse_shaped_residual(method, bound):
    """Exact (unsampled) residual after the accelerate part: zero for ZV/ZVD, <= Vtol EI."""
    part = accelerate_part(planner(method))
    assert np.max(move_residual(part, RIG, part.end_velocity)) <= bound


def test_mmzv_length_close_to_the_paper():
    """Paper Sec. 4.2.2: MMZV of 1.72 s; ours: 1/3 s ramp + sum of half periods = 1.739 s."""
    pl = planner('zv')
    assert pl.command_length == pytest.approx(V / A + np.pi * np.sum(1 / RIG.omega), rel=1e-12)
    assert pl.command_length == pytest.approx(1.72, rel=0.015)


def test_torb_queues_a_new_goal_until_rest():
    pl = planner('zvd')
    first = pl.plan(0.0, 1.0)
    move = pl.retarget(first, 1.0, -0.5)
    t = np.linspace(0.0, first.duration, 200, endpoint=False)
    for x0, x1 in zip(first.sample(t), move.sample(t), strict=True):
        np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-12)
    check(move, 0.0, -0.5)
    assert move.duration == pytest.approx(first.duration + pl.plan(1.0, -0.5).duration)


@pytest.mark.parametrize('jerk', [5.0, 0.0])
def test_ruckig_within_limits(jerk):
    pl = planner('ruckig', max_jerk=jerk)
    assert isinstance(pl, RuckigPlanner)
    move = pl.plan(0.2, 1.3)
    check(move, 0.2, 1.3, jerk=jerk or None)
    if jerk:
        assert move.duration == pytest.approx(1.1 / V + V / A + A / jerk, rel=1e-9)


@settings(max_examples=20, deadline=None)
@given(when=st.floats(0.0, 1.0),
       goal=st.floats(-1.0, 2.0).filter(lambda g: g == 0.0 or abs(g) > 1e-9))
def test_ruckig_retargets_at_once_without_jumps(when, goal):
    """Distances below Ruckig's resolution (~1e-12 m) are a zero-length step: left out."""
    pl = planner('ruckig', max_jerk=5.0)
    first = pl.plan(0.0, 1.0)
    t = when * first.duration
    move = pl.retarget(first, t, goal)
    eps = 1e-9
    left, right = move.sample(np.array([t - eps])), move.sample(np.array([t + eps]))
    for x0, x1, scale in zip(left, right, (V, A, 5.0), strict=True):
        assert abs(x1[0] - x0[0]) <= 3 * eps * scale
    check(move, 0.0, goal, jerk=5.0)


def test_unshaped_torb_leaves_residual_and_zv_does_not():
    torb = accelerate_part(TorbPlanner('torb', V, A))
    r = move_residual(torb, RIG, V)
    pulse = V / A
    np.testing.assert_allclose(r, np.abs(np.sinc(RIG.omega * pulse / 2 / np.pi)), atol=1e-12)
    shaped = TorbPlanner('zv', V, A, impulse.multi_mode(impulse.zv, RIG.omega, RIG.zeta))
    assert np.max(move_residual(accelerate_part(shaped), RIG, V)) <= 1e-12
