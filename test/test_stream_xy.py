"""The two-axis stream: straight lines at the sample instants, the queue, limits, stalls.

On the manual clock of ``conftest.py``: every sample is taken at a time the test sets.
Every expected value comes from the planner's own moves (``XYMove``, ``Move.at``).
"""

import math
import os
from functools import lru_cache

import installed
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.config import XYShaperConfig, load_params_file
from shaped_cmd_ros.planners.xy import build
from shaped_cmd_ros.stream import GoalRejected
from shaped_cmd_ros.stream_xy import XYStream, chain, end_point
from shaped_cmd_ros.timebase import STALL_PERIODS

GANTRY = os.path.join(installed.CONFIG, 'xy_gantry.yaml')
VALUES = load_params_file(GANTRY, 'shaper_xy')
CFG = XYShaperConfig.from_values(VALUES)
PERIOD = 1.0 / CFG.x.sample_rate
#: Largest deviation across the line of a straight move's setpoints, relative to the
#: largest coordinate involved (the positions are products and sums of O(1) numbers:
#: rounding, measured 1e-16 m below).
LINE = 1e-12
#: Slack on a per-axis limit over the samples: the samples are the move's exact values,
#: whose peaks the design keeps within the limit to rounding.
LIMIT = 1 + 1e-9


@lru_cache(maxsize=None)
def planner(y_modes=None, method='pic'):
    values = dict(VALUES, method=method)
    if y_modes:
        values['natural_frequencies_y'] = list(y_modes)
    return build(*XYShaperConfig.from_values(values).axes)


def run(stream, clock, until_rest=True, steps=None):
    """Sample the stream every period until it ends (or ``steps`` samples); return them."""
    out = []
    for _ in range(steps or 10 ** 6):
        clock.now += PERIOD
        sp, ended = stream.sample()
        out.append(sp)
        if ended and until_rest:
            break
    return out


def arrays(samples):
    p = np.array([s.position for s in samples])
    v = np.array([s.velocity for s in samples])
    a = np.array([s.acceleration for s in samples])
    return p, v, a


def across(p, start, goal) -> float:
    """Return the largest distance [m] of the points p from the line start -> goal."""
    d = np.subtract(goal, start)
    u = d / math.hypot(*d)
    q = p - start
    return float(np.max(np.abs(q[:, 0] * u[1] - q[:, 1] * u[0])))


def check_limits(v, a, cfg=CFG):
    for i, axis in enumerate(cfg.axes):
        assert np.max(np.abs(v[:, i])) <= axis.max_velocity * LIMIT
        assert np.max(np.abs(a[:, i])) <= axis.max_acceleration * LIMIT


def test_a_diagonal_goal_streams_the_straight_line_to_rest_at_the_goal(manual_clock):
    pl = planner()
    assert pl.straight
    stream = XYStream((0.1, -0.2), manual_clock, PERIOD)
    move = stream.go((1.1, 0.5), pl)
    assert stream.moving and stream.planner is pl and stream.started == 1
    samples = run(stream, manual_clock)
    p, v, a = arrays(samples)
    # Each sample is the move's exact value at its own time.
    for sp in samples[:-1:97]:
        want = move.sample(sp.time_from_start)
        assert sp.position == tuple(want[0]) and sp.velocity == tuple(want[1])
    worst = across(p, (0.1, -0.2), (1.1, 0.5))
    print(f'largest deviation from the line: {worst:.1e} m')
    assert worst <= LINE * 1.1
    check_limits(v, a)
    assert samples[-1].position == (1.1, 0.5) and samples[-1].velocity == (0.0, 0.0)
    assert not stream.moving and stream.last_move is move
    assert samples[-2].time_from_start < move.duration <= samples[-2].time_from_start + PERIOD


def test_a_goal_during_a_move_waits_for_its_end_and_the_latest_replaces_it(manual_clock):
    pl = planner()
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    first = stream.go((0.8, 0.6), pl)
    head = run(stream, manual_clock, steps=300)
    assert stream.go((0.0, 0.9), pl) is stream.queued  # replaced by the next one
    second = stream.go((-0.4, 0.2), pl)
    assert stream.queued is second and stream.move is first and stream.started == 1
    motion, start, moving = stream.current()
    assert moving and motion.duration == pytest.approx(first.duration + second.duration,
                                                       abs=1e-12)
    rest = run(stream, manual_clock)
    samples = head + rest
    assert stream.started == 2 and samples[-1].position == (-0.4, 0.2)
    # The first move to its end, then the second from its own t = 0 at that instant: no
    # gap, no jump, each a straight line of its own.
    t = np.array([s.time_from_start for s in samples])
    switch = int(np.argmax(np.diff(t) < 0)) + 1
    p, v, a = arrays(samples)
    assert across(p[:switch], (0.0, 0.0), (0.8, 0.6)) <= LINE
    assert across(p[switch:], (0.8, 0.6), (-0.4, 0.2)) <= LINE
    elapsed = manual_clock.now - start
    assert t[-2] + first.duration == pytest.approx(elapsed - PERIOD, abs=1e-9)
    want = motion.sample(t[switch:] + first.duration)
    np.testing.assert_allclose(p[switch:-1], want[0][:-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(p[:switch], first.sample(t[:switch])[0], rtol=0, atol=0)
    check_limits(v, a)


def test_a_goal_where_the_move_ends_drops_the_queued_one(manual_clock):
    pl = planner()
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    stream.go((0.5, 0.0), pl)
    run(stream, manual_clock, steps=10)
    stream.go((0.0, 0.5), pl)
    assert stream.go((0.5, 0.0), pl) is None and stream.queued is None
    assert run(stream, manual_clock)[-1].position == (0.5, 0.0)
    assert stream.go((0.5, 0.0), pl) is None and not stream.moving  # idle there


def test_stop_drops_the_queue_and_lets_the_move_end(manual_clock):
    pl = planner()
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    first = stream.go((0.3, 0.3), pl)
    stream.go((0.6, 0.0), pl)
    assert stream.stop() is first and stream.queued is None
    assert run(stream, manual_clock)[-1].position == (0.3, 0.3)
    assert stream.stop() is None


def test_limits_refuse_a_move_per_axis_and_leave_the_stream_as_it_was(manual_clock):
    pl = planner()
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    limits = ((-1.0, 1.0), (-0.5, 0.5))
    with pytest.raises(GoalRejected, match=r'outside position_limits \[-0.5, 0.5\] \(axis y\)'):
        stream.go((0.2, 0.7), pl, limits)
    assert not stream.moving and stream.last_move is None
    stream.go((0.2, 0.4), pl, limits)
    with pytest.raises(GoalRejected, match=r'\(axis x\)'):
        stream.go((1.5, 0.0), pl, limits)  # queued goals are checked too
    assert stream.queued is None
    # Exactly at a limit: the extrema are exact, so it is taken.
    assert stream.go((1.0, 0.5), pl, limits) is stream.queued
    low, high = stream.extent()
    assert low == pytest.approx((0.0, 1.0), abs=1e-12) and high[1] == 0.5


def test_a_stall_pauses_the_move_as_the_one_axis_stream_does(manual_clock):
    pl = planner()
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    move = stream.go((0.8, 0.6), pl)
    before = run(stream, manual_clock, steps=100)[-1]
    manual_clock.now += 10 * STALL_PERIODS * PERIOD
    after = run(stream, manual_clock, steps=1)[0]
    assert stream.stalls == 1
    assert stream.stalled_time == pytest.approx(10 * STALL_PERIODS * PERIOD, abs=1e-9)
    assert after.time_from_start == pytest.approx(before.time_from_start + PERIOD, abs=1e-9)
    assert after.position == tuple(move.sample(after.time_from_start)[0])
    # A wait at rest is no stall.
    run(stream, manual_clock)
    manual_clock.now += 1.0
    stream.sample()
    assert stream.stalls == 1


def test_different_modes_finish_together_within_each_axis_limits(manual_clock):
    pl = planner(y_modes=(3.1321,))
    assert not pl.straight
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    move = stream.go((1.0, 0.4), pl)
    assert move.x.duration == pytest.approx(move.y.duration, abs=1e-12)
    samples = run(stream, manual_clock)
    p, v, a = arrays(samples)
    check_limits(v, a)
    # Neither axis arrives before the other: both still move in the last sample period.
    assert np.all(np.abs(v[-2]) > 0.0) and samples[-1].position == (1.0, 0.4)


def test_other_methods_plan_each_axis_on_its_own(manual_clock):
    pl = planner(method='torb')
    assert not pl.straight
    stream = XYStream((0.0, 0.0), manual_clock, PERIOD)
    move = stream.go((1.0, 0.2), pl)
    assert move.y.duration < move.x.duration  # the short axis ends first, at rest
    p, v, a = arrays(run(stream, manual_clock))
    check_limits(v, a)
    assert tuple(p[-1]) == (1.0, 0.2)


def test_chain_is_the_first_move_then_the_second_from_its_end():
    pl = planner(method='torb')
    first, second = pl.plan((0.0, 0.0), (1.0, 0.2)), pl.plan((1.0, 0.2), (0.3, 0.9))
    both = chain(first, second)
    # Up to the junction, where the acceleration is the second's (the right limit).
    t = np.linspace(0.0, first.duration, 501, endpoint=False)
    for got, want in zip(both.sample(t), first.sample(t), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    t2 = np.linspace(0.0, second.duration, 501, endpoint=False)
    for got, want in zip(both.sample(first.duration + t2), second.sample(t2), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert (both.x.end_position, both.y.end_position) == (0.3, 0.9)
    assert both.duration == pytest.approx(first.duration + second.duration, abs=1e-12)


coordinate = st.floats(-1.5, 1.5).filter(lambda x: x == 0.0 or abs(x) > 1e-6)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(goals=st.lists(st.tuples(st.tuples(coordinate, coordinate), st.integers(0, 1500)),
                      min_size=1, max_size=4))
def test_random_goals_stream_straight_legs_within_limits_to_rest_at_the_last(goals):
    """Goals at random sample counts: every leg straight, limits kept, rest at the last."""

    class Clock:
        now = 0.0

        def __call__(self):
            return self.now

    clock, pl = Clock(), planner()
    stream = XYStream((0.0, 0.0), clock, PERIOD)
    moves, held = [], (0.0, 0.0)
    samples = []
    for goal, wait in goals:
        stream.go(goal, pl)
        held = goal
        for _ in range(wait):
            samples += run(stream, clock, steps=1)
            moves.append(stream.move)  # the move sampled (or the rest it ended in)
    while True:  # to the end, and one sample at rest at least
        samples += run(stream, clock, steps=1)
        moves.append(stream.move)
        if not stream.moving:
            break
    assert not stream.moving and samples[-1].position == held
    assert samples[-1].velocity == (0.0, 0.0)
    p, v, a = arrays(samples)
    check_limits(v, a)
    # Continuity: no sample jumps further than the fastest axis moves in a period.
    steps = np.abs(np.diff(p, axis=0))
    assert np.all(steps <= np.array([c.max_velocity for c in CFG.axes]) * PERIOD * LIMIT
                  + 1e-12)
    # Each sample lies on the line of the move it was taken from.
    for leg, rows in legs_of(moves):
        start, end = (leg.x.position, leg.y.position), end_point(leg)
        if start != end:
            scale = max(1.0, *np.abs(start), *np.abs(end))
            assert across(p[rows], start, end) <= LINE * scale


def legs_of(moves) -> list:
    """Return [(move, indices of its samples)] (moves[k] was in progress at sample k)."""
    out = []
    for k, move in enumerate(moves):
        if not out or out[-1][0] is not move:
            out.append((move, []))
        out[-1][1].append(k)
    return out
