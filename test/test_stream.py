"""The setpoint stream without ROS: sample-at-time, goals, retargeting, limits.

Every expected value comes from the core (``make_planner``, ``Move.sample``) at the times
the stream sampled, on a clock that only the test moves.
"""

import os

import installed
import numpy as np
import pytest

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.config import ShaperConfig, load_params_file
from shaped_cmd_ros.move import Move, PolySegment
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.residual import residual
from shaped_cmd_ros.stream import GoalRejected, Setpoint, Stream
from shaped_cmd_ros.timebase import STALL_PERIODS

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
CFG = ShaperConfig.from_values(load_params_file(QUINTUPLE, 'shaper'))
RATE = CFG.sample_rate
EXACT = 1e-9  # the stream is the design, to rounding


@pytest.fixture(scope='module')
def pic():
    """Return the planner of the quintuple config, as the node designs it."""
    return make_planner(CFG)


def test_stream_publishes_the_move_at_the_clock_time_whatever_the_tick_times(pic, manual_clock):
    clock = manual_clock
    stream = Stream(0.0, clock, 1.0 / RATE)
    # At rest: the held position, no time, no motion, not the end of a move.
    assert stream.sample() == (Setpoint(0.0, 0.0, 0.0, 0.0), False) and not stream.moving
    move = stream.go(0.2, pic)
    assert stream.moving and move.end_position == pytest.approx(0.2, abs=1e-12)
    start = clock.now
    rng = np.random.default_rng(1)
    seen, ended = [], 0
    while ended == 0:
        # Irregular ticks, some late by up to the stall threshold: each sample is the
        # move's at its own time, so jitter and late ticks change only where they fall.
        clock.now += rng.choice([0.3, 1.0, 1.7, STALL_PERIODS]) / RATE
        sp, end = stream.sample()
        ended += end
        seen.append((clock.now, sp))
    *moving, (_, last) = seen
    for now, sp in moving:
        # The clock's time since the start, in the whole nanoseconds of time_from_start.
        assert sp.time_from_start == round((now - start) * 1e9) / 1e9
        p, v, a = move.sample(np.array([sp.time_from_start]))
        assert (sp.position, sp.velocity, sp.acceleration) == (p[0], v[0], a[0])
    assert len(moving) > 100
    assert (last.time_from_start, last.velocity, last.acceleration) == (0.0, 0.0, 0.0)
    assert last.position == move.end_position and not stream.moving
    assert stream.sample() == (last, False)
    assert stream.stalls == 0


def test_a_stall_of_the_stream_pauses_the_move_instead_of_jumping(pic, manual_clock):
    """Held up beyond STALL_PERIODS, the stream resumes one period after where it stopped."""
    stream = Stream(0.0, manual_clock, 1.0 / RATE)
    move = stream.go(0.5, pic)
    times = []
    for gap in [1.0] * 300 + [250.0] + [1.0] * 10 + [STALL_PERIODS + 0.5] + [1.0] * 10:
        manual_clock.now += gap / RATE  # a 0.5 s stall (SIGSTOP), then one just beyond
        sp, _ = stream.sample()
        times.append(sp.time_from_start)
        p, v, a = move.at(sp.time_from_start)
        assert (sp.position, sp.velocity, sp.acceleration) == (p, v, a)
    steps = np.diff(times) * RATE
    assert np.allclose(steps, 1.0, atol=1e-6)  # no jump anywhere: the move time paused
    assert stream.stalls == 2
    assert stream.stalled_time == pytest.approx((249.0 + STALL_PERIODS - 0.5) / RATE)


@pytest.mark.parametrize('method', ['pic', 'wic', 'torb', 'zvd', 'ruckig'])
def test_stop_brings_every_method_to_rest_early_and_continuously(method, manual_clock):
    planner = make_planner(CFG.for_method(method))
    stream = Stream(0.0, manual_clock, 1.0 / RATE)
    first = stream.go(2.0, planner)
    manual_clock.now += 0.4 * first.duration
    stopped = stream.stop()
    assert stopped.end_velocity == pytest.approx(0.0, abs=1e-9)
    # The shaped methods and Ruckig stop early; TORB-like ones finish the motion.
    assert stopped.duration <= first.duration
    # Equal up to the switch, then at rest within the limits, with no jump.
    t = np.linspace(0.0, stopped.duration, 20001)
    p, v, a = stopped.sample(t)
    assert np.max(np.abs(v)) <= CFG.max_velocity * (1 + 1e-9)
    assert np.max(np.abs(a)) <= CFG.max_acceleration * (1 + 1e-9)
    assert np.max(np.abs(np.diff(p))) < CFG.max_velocity * t[1] * 1.01
    kept = t <= 0.4 * first.duration
    np.testing.assert_allclose(p[kept], first.sample(t[kept])[0], rtol=0, atol=1e-12)
    if method in ('pic', 'wic', 'ruckig'):
        assert stopped.duration < first.duration
    if method in ('pic', 'wic'):
        # At most the segment in progress and one shaped stop: within two tau.
        assert stopped.duration <= 0.4 * first.duration + 2 * planner.command_length + 1e-9
        res = residual(stopped.sample(sample_times(stopped.duration, RATE))[2], 1 / RATE,
                       CFG.modes, velocity=planner.cruise_velocity)
        assert np.max(res) < 1e-4  # the sampling bound of test_move, at 500 Hz
    again = stream.stop()  # from a little later: it cannot end later
    assert again.duration <= stopped.duration + 1e-9
    assert again.end_velocity == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_a_flood_of_goals_during_a_rest_to_rest_move_keeps_one_pending(manual_clock):
    """TORB and the impulse shapers queue a goal until rest: a newer one replaces it."""
    planner = make_planner(CFG.for_method('zvd'))
    stream = Stream(0.0, manual_clock, 1.0 / RATE)
    first = stream.go(1.0, planner)
    rng = np.random.default_rng(3)
    for goal in rng.uniform(-1.0, 1.0, 200):
        manual_clock.now += 1e-3
        stream.go(float(goal), planner)
    last = stream.move
    assert last.end_position == pytest.approx(goal, abs=1e-9)
    # The move in progress, then one move to the latest goal: no backlog.
    assert last.duration == pytest.approx(
        first.duration + planner.plan(1.0, float(goal)).duration, rel=1e-9)


def test_a_goal_at_the_current_position_or_goal_changes_nothing(pic, manual_clock):
    clock = manual_clock
    stream = Stream(0.1, clock)
    assert stream.go(0.1, pic) is None and not stream.moving
    move = stream.go(0.3, pic)
    clock.now += 0.5
    assert stream.go(move.end_position, pic) is None and stream.move is move


def test_a_goal_while_accelerating_takes_effect_once_the_segment_has_ended(pic, manual_clock):
    clock = manual_clock
    stream = Stream(0.0, clock, 1.0 / RATE)
    first = stream.go(0.6, pic)
    clock.now += 0.5  # inside the accelerate segment (tau = 1.09 s): modes not at rest
    final = stream.go(0.1, pic)
    tau = pic.command_length
    kept = np.linspace(0.0, tau, 1000)  # at tau itself f(0) of the next shape: 0 to rounding
    for x, y in zip(first.sample(kept), final.sample(kept), strict=True):
        assert np.max(np.abs(x - y)) <= EXACT
    later = np.linspace(tau + 0.01, first.duration, 100)
    assert np.all(first.sample(later)[1] != final.sample(later)[1])  # it stops from tau on
    assert final.end_position == pytest.approx(0.1, abs=1e-12)


class SlowPlanner:
    """A planner whose retarget takes ``delay`` seconds of the fake clock.

    Meanwhile the stream goes on sampling, as the stream thread does during a replanning.
    """

    def __init__(self, planner, clock, stream, delay, growth=1.0):
        self.planner, self.clock, self.stream, self.delay = planner, clock, stream, delay
        self.growth = growth  # factor on the delay from one retarget to the next
        self.method, self.command_length = planner.method, planner.command_length
        self.requests, self.samples = [], []

    def plan(self, position, goal, velocity=0.0):
        """Plan as the wrapped planner."""
        return self.planner.plan(position, goal, velocity)

    def retarget(self, move, t, goal):
        """Retarget as the wrapped planner, sampling the stream while the clock runs."""
        self.requests.append(t)
        steps = max(1, round(self.delay * RATE))  # a sample a period: no stall of the stream
        for _ in range(steps):
            self.clock.now += self.delay / steps
            self.samples.append(self.stream.sample()[0])
        self.delay *= self.growth
        return self.planner.retarget(move, t, goal)


def test_a_retarget_switches_only_after_every_published_sample(pic, manual_clock):
    clock = manual_clock
    stream = Stream(0.0, clock, 1.0 / RATE)
    slow = SlowPlanner(pic, clock, stream, delay=0.2)
    first = stream.go(0.6, slow)
    clock.now += 1.5  # cruising
    final = stream.go(0.1, slow)
    # Too slow for the first lead: asked again with longer leads until no sample had gone
    # out past the requested switch; every sample taken meanwhile is the final move's.
    assert len(slow.requests) > 1 and slow.requests == sorted(slow.requests)
    assert slow.samples[-1].time_from_start <= slow.requests[-1]
    for sp in slow.samples:
        p, v, a = final.sample(np.array([sp.time_from_start]))
        assert (sp.position, sp.velocity, sp.acceleration) == (p[0], v[0], a[0])
    t = np.linspace(0.0, slow.requests[-1], 500)
    for x, y in zip(first.sample(t), final.sample(t), strict=True):
        np.testing.assert_array_equal(x, y)
    assert final.end_position == pytest.approx(0.1, abs=1e-12)


@pytest.mark.slow
def test_a_replanning_that_never_keeps_up_is_refused(pic, manual_clock):
    clock = manual_clock
    stream = Stream(0.0, clock, 1.0 / RATE)
    first = stream.go(50.0, pic)  # long enough not to end during the attempts
    clock.now += 1.5
    # Each attempt takes longer than the lead it was given, however it grows.
    hopeless = SlowPlanner(pic, clock, stream, delay=0.2, growth=3.0)
    stream._planner = hopeless  # the move's own planner retargets it
    with pytest.raises(GoalRejected, match='falling behind'):
        stream.go(0.1, pic)
    assert stream.move is first


class OvershootPlanner:
    """Every move goes up to 1 m before it comes back to 0.2 m."""

    method, command_length = 'overshoot', 1.0

    def plan(self, position, goal, velocity=0.0):
        """Return the overshooting move."""
        return Move.of(position, 0.0, [PolySegment(1.0, (1.0,)), PolySegment(1.0, (-1.0,)),
                                       PolySegment(1.0, (-0.8,)), PolySegment(1.0, (0.8,))])


def test_a_move_that_would_pass_a_limit_is_refused(manual_clock):
    stream = Stream(0.0, manual_clock)
    move = OvershootPlanner().plan(0.0, 0.2)
    assert move.end_position == pytest.approx(0.2)
    with pytest.raises(GoalRejected, match='outside position_limits'):
        stream.go(0.2, OvershootPlanner(), (-0.5, 0.5))
    assert not stream.moving
    assert stream.go(0.2, OvershootPlanner(), (-0.5, 1.0)) is not None


def test_a_far_goal_is_checked_from_the_exact_extrema_at_a_cost_independent_of_distance(
        pic, manual_clock):
    # Sampling the path at 1 kHz asked 24 TiB for 1e9 m; the extrema are a few roots.
    stream = Stream(0.0, manual_clock, 1.0 / RATE)
    with pytest.raises(GoalRejected, match='outside position_limits'):
        stream.go(1e9, pic, (-1.0, 1e9 - 1.0))
    move = stream.go(1e9, pic, (-1.0, 1e9))
    assert move.duration > 3e9 and move.end_position == 1e9
    assert move.extent() == (0.0, 1e9)
