"""Moves: rest to rest within the limits, exact kinematics, zero residual, retargeting."""

from functools import lru_cache

import numpy as np
import pytest
from families import FAMILY
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.config import ShaperConfig
from shaped_cmd_ros.design import design_shaped
from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.move import Move, PlanningError, PolySegment, ShapedSegment
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.planners.shaped import ShapedPlanner
from shaped_cmd_ros.residual import residual

RIG = Modes([4.71, 10.3, 17.4, 20.9, 30.6], 0.02)
A_MAX, V_MAX, RATE = 0.9, 0.3, 500.0
LIMIT = 1.0 + 1e-9


@lru_cache(maxsize=None)
def planner(method):
    d = design_shaped(FAMILY[method], RIG, V_MAX, A_MAX)
    return ShapedPlanner(method, d.shape, d.tau, d.velocity)


@lru_cache(maxsize=None)
def any_planner(method):
    """Return the planner of any method for the rig, as the node builds it."""
    return make_planner(ShaperConfig(tuple(RIG.omega), A_MAX, V_MAX, method=method,
                                     damping_ratios=(0.02,)))


def sampling_bound(pl, move, h):
    """Rigorous bound of the sampled (linear-hold) residual of a zero-residual move.

    Per shaped segment |dZ| <= tau h^2 max|f''| / 8 (interpolation error of f); over U.
    """
    u = max(abs(s.dv) for s in move.segments if isinstance(s, ShapedSegment))
    f2 = u / pl.tau ** 3 * pl.shape.peak(2)
    count = sum(isinstance(s, ShapedSegment) for s in move.segments)
    return count * pl.tau * h ** 2 * f2 / 8 / u


def check_rest_to_rest(pl, move, start, goal):
    t = sample_times(move.duration, RATE)
    p, v, a = move.sample(t)
    assert (p[0], v[0], a[0]) == (start, 0.0, 0.0)
    assert p[-1] == pytest.approx(goal, abs=1e-12) and v[-1] == 0.0 and a[-1] == 0.0
    assert move.end_velocity == pytest.approx(0.0, abs=1e-15)
    assert np.max(np.abs(a)) <= A_MAX * LIMIT
    assert np.max(np.abs(v)) <= V_MAX * LIMIT
    peak_v = np.max(np.abs(v))
    if peak_v > 0:
        r = residual(a, 1.0 / RATE, RIG, velocity=peak_v, hold='foh')
        assert np.max(r) <= sampling_bound(pl, move, 1.0 / RATE)
    return t, p, v, a


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(method=st.sampled_from(['pic', 'wic']), start=st.floats(-1.0, 1.0),
       distance=st.floats(-3.0, 3.0).filter(lambda d: abs(d) > 1e-9))
def test_random_moves_are_rest_to_rest_within_limits(method, start, distance):
    pl = planner(method)
    move = pl.plan(start, start + distance)
    check_rest_to_rest(pl, move, start, start + distance)


def test_short_move_lowers_the_velocity_and_has_no_cruise():
    pl = planner('pic')
    move = pl.plan(0.0, 0.05)
    assert len(move.segments) == 2
    assert move.duration == pytest.approx(2 * pl.tau)
    check_rest_to_rest(pl, move, 0.0, 0.05)


def test_long_move_cruises_at_max_velocity():
    pl = planner('wic')
    move = pl.plan(2.0, -1.0)
    assert [type(s) for s in move.segments] == [ShapedSegment, PolySegment, ShapedSegment]
    _, _, v, _ = check_rest_to_rest(pl, move, 2.0, -1.0)
    assert np.min(v) == pytest.approx(-V_MAX, rel=1e-12)


def test_empty_move():
    move = planner('pic').plan(0.3, 0.3)
    assert move.duration == 0.0 and move.segments == ()
    p, v, a = move.sample(np.array([0.0, 1.0]))
    assert p.tolist() == [0.3, 0.3] and v.tolist() == [0.0, 0.0] and a.tolist() == [0.0, 0.0]


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_kinematics_are_integrals_of_each_other(method):
    """v(t) - v(0) = int a and p(t) - p(0) = int v, by Gauss quadrature: to 1e-12."""
    move = planner(method).plan(0.0, 1.0)
    x, w = np.polynomial.legendre.leggauss(80)
    for lo, hi in zip(move.starts[:-1], move.starts[1:], strict=True):
        for t1 in (lo + 0.37 * (hi - lo), hi):
            nodes, weights = lo + 0.5 * (t1 - lo) * (x + 1), 0.5 * (t1 - lo) * w
            p, v, a = move.sample(nodes)
            (p0, p1), (v0, v1), _ = move.sample(np.array([lo + 1e-300, t1]))
            assert v1 - v0 == pytest.approx(np.sum(weights * a), abs=1e-12)
            assert p1 - p0 == pytest.approx(np.sum(weights * v), abs=1e-12)


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_continuous_at_segment_boundaries(method):
    move = planner(method).plan(0.0, 1.0)
    eps = 1e-9
    before = move.sample(move.starts[1:-1] - eps)
    after = move.sample(move.starts[1:-1] + eps)
    for x0, x1, scale in zip(before, after, (V_MAX, A_MAX, 1e3), strict=True):
        assert np.max(np.abs(x1 - x0)) <= 3 * eps * scale


@pytest.mark.slow
@settings(max_examples=30, deadline=None)
@given(method=st.sampled_from(['pic', 'wic']), when=st.floats(0.0, 1.0),
       goal=st.floats(-1.5, 2.5))
def test_retarget_is_continuous_and_zero_residual(method, when, goal):
    """A new goal at any time: no jump, rest at the new goal, residual as a single move."""
    pl = planner(method)
    first = pl.plan(0.0, 1.0)
    t = when * first.duration
    move = pl.retarget(first, t, goal)
    switch = first.next_switch(t)
    assert switch >= t
    # Identical to the first move up to the switch.
    probe = np.linspace(0.0, switch, 50)
    for x0, x1 in zip(first.sample(probe), move.sample(probe), strict=True):
        np.testing.assert_allclose(x1, x0, rtol=0, atol=1e-12)
    eps = 1e-9
    left, right = move.sample(np.array([switch - eps])), move.sample(np.array([switch + eps]))
    for x0, x1, scale in zip(left, right, (V_MAX, A_MAX, 1e3), strict=True):
        assert abs(x1[0] - x0[0]) <= 3 * eps * scale
    check_rest_to_rest(pl, move, 0.0, goal)


def test_retarget_during_accelerate_takes_effect_at_its_end():
    pl = planner('pic')
    first = pl.plan(0.0, 1.0)
    assert first.next_switch(0.5 * pl.tau) == pytest.approx(pl.tau)
    move = pl.retarget(first, 0.5 * pl.tau, 0.2)
    assert move.segments[0] == first.segments[0]


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_scalar_path_equals_the_vectorised_one(method):
    """Move.at (the streaming path) and Move.sample agree to rounding, ends included."""
    pl = planner(method)
    move = pl.retarget(pl.plan(0.0, 1.0), 2.0, -0.5)
    t = np.concatenate([np.linspace(-0.1, move.duration + 0.5, 2001), move.starts])
    expected = np.array(move.sample(t)).T
    got = np.array([move.at(x) for x in t])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)


def test_cutting_inside_a_shaped_segment_is_refused():
    move = planner('pic').plan(0.0, 1.0)
    with pytest.raises(ValueError, match='polynomial'):
        move.until(0.5 * move.segments[0].duration)


def test_poly_segment_split_is_exact():
    seg = PolySegment(2.0, (0.5, -0.3, 0.1))
    left, right = seg.split(0.7)
    whole = Move.of(0.0, 0.2, [seg])
    parts = Move.of(0.0, 0.2, [left, right])
    t = np.linspace(0, 2, 41)
    for x0, x1 in zip(whole.sample(t), parts.sample(t), strict=True):
        np.testing.assert_allclose(x1, x0, atol=1e-14)


def _dense_extent(move, t0=0.0):
    t = np.linspace(t0, move.duration, 200_001)
    p = move.sample(t)[0]
    return p.min(), p.max()


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(method=st.sampled_from(['pic', 'wic', 'torb', 'zvd', 'ruckig']),
       distance=st.floats(-2.0, 2.0).filter(lambda d: abs(d) > 1e-3),
       v0=st.floats(-0.3, 0.3), t0=st.floats(0.0, 1.0))
def test_extent_is_the_exact_extremum_of_the_path(method, distance, v0, t0):
    """The extrema from the segments' closed forms bound, and meet, a dense sampling."""
    pl = any_planner(method)
    move = (pl.plan(0.0, distance, v0) if method in ('pic', 'wic', 'ruckig')
            else pl.plan(0.0, distance))
    t0 *= move.duration
    low, high = move.extent(t0)
    dense_low, dense_high = _dense_extent(move, t0)
    # Dense samples are h = duration / 2e5 apart: they miss an extremum by at most
    # max|a| h^2 / 8, under 1e-9 m here; the closed form is exact to rounding.
    assert low <= dense_low + 1e-12 and high >= dense_high - 1e-12
    assert dense_low - low <= 1e-9 and high - dense_high <= 1e-9


def test_a_shaped_segment_that_reverses_has_its_turning_point_found():
    # Velocity 0.1 m/s, then a shaped change of -0.3 m/s: the path turns back once.
    pl = planner('pic')
    seg = ShapedSegment(pl.shape, pl.tau, -0.3)
    move = Move.of(0.0, 0.1, [seg])
    (root,) = seg.stationary(0.1)
    assert move.sample([root])[1][0] == pytest.approx(0.0, abs=1e-14)
    assert move.extent()[1] == pytest.approx(move.sample([root])[0][0], abs=1e-15)


def test_a_plan_that_does_not_close_is_a_planning_error():
    with pytest.raises(PlanningError, match='not at rest at 2.0 m'):
        Move.of(0.0, 0.0, [PolySegment(1.0, (1.0,)), PolySegment(1.0, (-1.0,))], goal=2.0)
    assert issubclass(PlanningError, ValueError)


@pytest.mark.parametrize('method', ['torb', 'zv', 'ruckig', 'pic'])
def test_at_a_segment_boundary_the_value_is_the_right_limit(method):
    """TORB starts with a step: its first sample is a_max, not 0 (a one-sample ramp)."""
    move = any_planner(method).plan(0.0, 1.0)
    first = move.segments[0].start_acceleration
    assert move.sample([0.0])[2][0] == first == move.at(0.0)[2]
    assert move.sample([-1e-9])[2][0] == 0.0
    if method == 'torb':
        assert first == 0.9
    for k in range(1, len(move.segments)):
        t = move.starts[k]
        p, v, a = (x[0] for x in move.sample([t]))
        assert (p, v) == tuple(move.state[k]) and a == move.segments[k].start_acceleration
        assert move.at(t) == (p, v, a)
    assert move.sample([move.duration])[2][0] == 0.0
