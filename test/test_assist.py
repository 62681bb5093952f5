"""Operator assist without ROS: velocity requests through the stream on a manual clock.

Every expected value comes from the core (the planners' own moves and closed forms) at
the times the stream sampled; the limits are checked on exact extrema of the moves.
"""

import math
import os

import installed
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_move import sampling_bound

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.config import ShaperConfig, load_params_file
from shaped_cmd_ros.move import Cruise, Move, ShapedSegment
from shaped_cmd_ros.planners import METHODS, make_planner
from shaped_cmd_ros.residual import move_residual, residual
from shaped_cmd_ros.stream import Stream

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
CFG = ShaperConfig.from_values(load_params_file(QUINTUPLE, 'shaper'))
RATE = CFG.sample_rate
PERIOD = 1.0 / RATE
#: The stream is sampled every TICK periods in the long runs (below STALL_PERIODS).
TICK = 4
LIMITS = (-0.4, 0.6)
SHAPED = ('pic', 'wic')
IMPULSE = ('zv', 'zvd')  # zero residual by design (EI leaves up to 5 % per mode)
#: Rounding of positions [m] near 1 m (the closed-form sums of a move, and its extrema at
#: the roots of the velocity).
ROUNDING = 1e-12


def planner(method):
    if method not in _planners:
        _planners[method] = make_planner(CFG.for_method(method))
    return _planners[method]


_planners = {}


def peaks(move):
    """Return the exact max |v| [m/s] and max |a| [m/s^2] of ``move`` from its closed forms.

    Shaped segments: |a| = |dv| max|g| / tau, v = v0 + dv G(s) between v0 + dv min G and
    v0 + dv max G (each found to 1e-10 in s by ``Shape.extrema``); polynomial segments (degree
    <= 1 here): extrema at the ends or where a = 0.
    """
    v_peak, a_peak = abs(move.velocity), 0.0
    for seg, (_, v0) in zip(move.segments, move.state[:-1], strict=True):
        if isinstance(seg, ShapedSegment):
            g = seg.shape
            a_peak = max(a_peak, abs(seg.dv) / seg.duration * g.peak())
            low, high = g.extrema(-1)
            low, high = min(low, 0.0), max(high, 0.0)
            v_peak = max(v_peak, abs(v0 + seg.dv * high), abs(v0 + seg.dv * low))
            continue
        assert len(seg.coeffs) <= 2
        t = [0.0, seg.duration]
        if len(seg.coeffs) == 2 and seg.coeffs[1] != 0.0:
            t.append(min(max(-seg.coeffs[0] / seg.coeffs[1], 0.0), seg.duration))
        a, dv, _ = seg.kinematics(np.array(t))
        a_peak = max(a_peak, float(np.max(np.abs(a))))
        v_peak = max(v_peak, float(np.max(np.abs(v0 + dv))))
    return v_peak, a_peak


class Recorder:
    """Drives a stream as the node does and records its samples and motions.

    A motion runs from rest to rest; its final move (the latest installed before it came
    to rest) is the one every sample of it must equal.
    """

    def __init__(self, stream, clock, planner, limits=()):
        self.stream, self.clock, self.planner, self.limits = stream, clock, planner, limits
        self.samples = []  # (time_from_start, p, v, a)
        self.motions = []  # final move of each motion, in order
        self.motion_of = []  # index in motions of each moving sample, else None

    def tick(self, count=1):
        """Advance the clock by TICK periods and sample, ``count`` times."""
        for _ in range(count):
            self.clock.now += TICK * PERIOD
            sp, _ = self.stream.sample()
            self.samples.append((sp.time_from_start, sp.position, sp.velocity,
                                 sp.acceleration))
            self.motion_of.append(len(self.motions) - 1 if sp.time_from_start > 0.0 else None)

    def _after(self, was_moving, before):
        move = self.stream.last_move
        if move is not before:
            if was_moving:
                self.motions[-1] = move
            else:
                self.motions.append(move)

    def request(self, velocity):
        """Send one velocity request [m/s]."""
        was_moving, before = self.stream.moving, self.stream.last_move
        self.stream.velocity(velocity, self.planner, self.limits)
        self._after(was_moving, before)

    def run(self, requests, ticks_after=0):
        """Apply ``requests`` [(ticks to wait, velocity)], then sample ``ticks_after``."""
        for wait, velocity in requests:
            self.tick(wait)
            self.request(velocity)
        self.tick(ticks_after)

    def finish(self):
        """Stop the stream and sample it to rest."""
        was_moving, before = self.stream.moving, self.stream.last_move
        self.stream.stop()
        self._after(was_moving, before)
        for _ in range(100_000):
            if not self.stream.moving:
                return
            self.tick()
        raise AssertionError('the stop never ended')

    def runs(self):
        """Return the samples of each motion (none for one shorter than a tick)."""
        return [[s for s, k in zip(self.samples, self.motion_of, strict=True) if k == i]
                for i in range(len(self.motions))]


def check_samples_are_the_move(samples, move):
    """Every sample of a motion is its final move's exact value at its time."""
    for t, p, v, a in samples:
        assert (p, v, a) == move.at(t)


def check_continuous(move, smooth):
    """p, v (and for ``smooth`` methods a) continuous at every segment boundary."""
    eps = 1e-9
    edges = move.starts[1:-1]
    if edges.size == 0:
        return
    left, right = move.sample(edges - eps), move.sample(edges)
    bounds = (CFG.max_velocity * eps * 3, CFG.max_acceleration * eps * 3, None)
    for name, x0, x1, bound in zip('pva', left, right, bounds, strict=True):
        if name == 'a':
            if smooth:
                assert np.max(np.abs(x1 - x0)) <= 1e-6 * CFG.max_acceleration
        else:
            assert np.max(np.abs(x1 - x0)) <= bound


def check_residual(method, move):
    """Check zero residual in the design modes once at rest.

    Within the sampling bound for PIC, WIC at the sample rate (test_move.sampling_bound),
    exactly for ZV, ZVD (1e-9).
    """
    if method in SHAPED:
        shaped = [s for s in move.segments if isinstance(s, ShapedSegment)]
        if not shaped:
            return
        u = max(abs(s.dv) for s in shaped)
        a = move.sample(sample_times(move.duration, RATE))[2]
        r = residual(a, PERIOD, CFG.modes, velocity=u, hold='foh')
        assert np.max(r) <= sampling_bound(planner(method), move, PERIOD)
    elif method in IMPULSE:
        assert np.max(move_residual(move, CFG.modes, CFG.max_velocity)) <= 1e-9


#: Request values [m/s]: beyond the clamp, and tiny ones (below a method's slowest cruise).
SPECIAL = [0.0, 0.3, -0.3, 0.5, -0.5, 1.2e-7, -3e-9, 2e-8, -1.5e-5]
requests = st.lists(st.tuples(st.integers(0, 300),
                              st.one_of(st.floats(-0.45, 0.45), st.sampled_from(SPECIAL))),
                    min_size=1, max_size=6)


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(method=st.sampled_from(METHODS), sequence=requests,
       limits=st.sampled_from([(), LIMITS]), tail=st.integers(0, 2000))
def test_random_requests_stay_within_the_limits_and_stop_without_residual(
        method, sequence, limits, tail):
    from conftest import ManualClock

    clock = ManualClock()
    pl = planner(method)
    rec = Recorder(Stream(0.0, clock, PERIOD), clock, pl, limits)
    rec.run(sequence, ticks_after=tail)
    rec.finish()
    runs = rec.runs()
    # The stream is one move per motion, sample for sample: every switch kept what had
    # gone out, and each motion ended at rest.
    assert -1 not in rec.motion_of  # no motion without a move
    assert not rec.samples or (rec.samples[-1][0] == 0.0 and rec.samples[-1][2:] == (0.0, 0.0))
    for samples, move in zip(runs, rec.motions, strict=True):
        assert not move.cruising
        check_samples_are_the_move(samples, move)
        v_peak, a_peak = peaks(move)
        assert v_peak <= CFG.max_velocity * (1 + 1e-9)
        assert a_peak <= CFG.max_acceleration * (1 + 1e-9)
        check_continuous(move, smooth=method in SHAPED)
        check_residual(method, move)
        if limits:
            low, high = move.extent()
            assert limits[0] - ROUNDING <= low and high <= limits[1] + ROUNDING
    if limits:
        assert all(limits[0] - ROUNDING <= s[1] <= limits[1] + ROUNDING for s in rec.samples)


@pytest.mark.parametrize('method', METHODS)
def test_a_request_from_rest_is_one_change_then_a_cruise_for_ever(method, manual_clock):
    pl = planner(method)
    stream = Stream(0.0, manual_clock, PERIOD)
    move = stream.velocity(0.2, pl)
    assert move.cruising and move.end_velocity == pytest.approx(0.2, abs=1e-12)
    assert move.extent() == (0.0, math.inf)
    # Long after the change: still cruising, exactly on the move's extrapolation.
    manual_clock.now += move.duration + 100.0
    sp, ended = stream.sample()
    assert not ended and stream.moving
    p, v, a = move.at(sp.time_from_start)
    assert (sp.position, sp.velocity, sp.acceleration) == (p, v, a)
    assert v == pytest.approx(0.2, abs=1e-12) and a == 0.0
    assert p == pytest.approx(move.end_position + 0.2 * (sp.time_from_start - move.duration))
    # Requests beyond the limit are clamped to the cruise velocity.
    manual_clock.now += 1.0
    faster = stream.velocity(-7.0, pl)
    assert faster.end_velocity == pytest.approx(-pl.cruise_velocity, abs=1e-12)


def test_a_pic_change_is_one_segment_and_a_large_reversal_goes_through_rest(manual_clock):
    pl = planner('pic')
    u, tau = pl.cruise_velocity, pl.command_length
    up = pl.change_velocity(Move.rest(0.0), 0.0, -u)
    back = pl.change_velocity(up, tau + 1.0, u)  # |dv| = 2 U: two segments
    shaped = [s for s in back.segments if isinstance(s, ShapedSegment)]
    assert [s.dv for s in shaped] == [-u, u, u]
    # Through rest: the second ends where a stop from -U would, at v = 0.
    stop = back.segments.index(shaped[1])
    assert back.state[stop + 1, 1] == pytest.approx(0.0, abs=1e-12)
    assert peaks(back)[1] <= CFG.max_acceleration * (1 + 1e-9)
    small = pl.change_velocity(pl.change_velocity(Move.rest(0.0), 0.0, -0.1), tau, 0.1)
    assert [s.dv for s in small.segments if isinstance(s, ShapedSegment)] == pytest.approx(
        [-0.1, 0.2], abs=1e-15)


@pytest.mark.parametrize('method', METHODS)
def test_a_request_toward_a_limit_stops_exactly_there_at_the_latest_start(method,
                                                                           manual_clock):
    pl = planner(method)
    stream = Stream(0.0, manual_clock, PERIOD)
    move = stream.velocity(0.25, pl, LIMITS)
    assert not move.cruising and move.end_position == LIMITS[1]
    assert move.extent() == pytest.approx((0.0, LIMITS[1]), abs=ROUNDING)
    cruise = [i for i, s in enumerate(move.segments) if isinstance(s, Cruise)]
    if cruise:
        # The stop that follows the cruise is the method's own stop from the cruise
        # speed, so the cruise ends exactly where that stop must begin.
        (k,) = cruise
        speed, begin = move.state[k, 1], move.state[k + 1, 0]
        assert speed == pytest.approx(0.25, abs=1e-15) or (
            method in IMPULSE + ('ei',) and 0.0 < speed < 0.25)
        stop = Move.of(0.0, speed, pl.velocity_change(speed, 0.0, 0.0))
        assert begin == pytest.approx(LIMITS[1] - stop.end_position, abs=1e-12)
        if method in SHAPED:  # closed form: v tau (1 - c)
            c = float(pl.shape(np.array([1.0]), -2)[0])
            assert stop.end_position == pytest.approx(speed * pl.tau * (1 - c), rel=1e-12)
    else:
        # 0.6 m too short for the impulse shapers' long change and stop at 0.25 m/s: the
        # speed is lowered until the change and the stop alone end at the limit.
        assert method in IMPULSE + ('ei',)
        speed = np.max(move.state[:, 1])
        assert 0.0 < speed < 0.25
        change = pl.velocity_change(0.0, 0.0, speed)
        both = Move.of(0.0, 0.0, change + pl.velocity_change(speed, 0.0, 0.0))
        assert both.end_position == pytest.approx(LIMITS[1], abs=1e-12)
    # Streamed to the end without another request: at rest at the limit, never past it.
    rec = Recorder(stream, manual_clock, pl)
    rec.tick(int(move.duration * RATE / TICK) + 2)
    assert not stream.moving and rec.samples[-1] == (0.0, LIMITS[1], 0.0, 0.0)
    assert max(s[1] for s in rec.samples) <= LIMITS[1] + ROUNDING
    # At the limit, a request further out moves nothing; one back is taken.
    assert stream.velocity(0.1, pl, LIMITS) is None and not stream.moving
    assert stream.velocity(-0.1, pl, LIMITS).end_position == LIMITS[0]


@pytest.mark.parametrize('method', METHODS)
def test_near_a_limit_the_velocity_is_lowered_to_stop_at_it(method, manual_clock):
    pl = planner(method)
    start = LIMITS[1] - 0.01
    move = pl.change_velocity(Move.rest(start), 0.0, 0.3, LIMITS)
    assert move.end_position == LIMITS[1] and not move.cruising
    v_peak, a_peak = peaks(move)
    assert v_peak < 0.3  # lowered: 1 cm is too short to reach and leave 0.3 m/s
    assert move.extent()[1] <= LIMITS[1] + ROUNDING and a_peak <= CFG.max_acceleration * (1 + 1e-9)


def cruising_stream(method, clock, velocity):
    """Return a stream cruising at ``velocity`` after one warm-up replanning.

    The stream leads a switch by twice the latest planning time it measured (0.05 s
    guessed before the first one); on the manual clock that is zero, so from the warm-up
    on the lead is the least one, two periods.
    """
    pl = planner(method)
    stream = Stream(0.0, clock, PERIOD)
    stream.velocity(0.5 * velocity, pl)
    clock.now += PERIOD
    stream.sample()
    stream.velocity(velocity, pl)
    for _ in range(round((stream.move.duration + 0.5) * RATE)):
        clock.now += PERIOD
        stream.sample()
    return stream


def first_change(stream, clock, old, limit=5000):
    """Return how many samples after now the stream first differs from ``old``."""
    for k in range(1, limit):
        clock.now += PERIOD
        sp, _ = stream.sample()
        if (sp.position, sp.velocity, sp.acceleration) != old.at(sp.time_from_start):
            return k
    raise AssertionError('the request never changed the stream')


#: Latency [samples] of a request during a cruise: the switch is the request time plus
#: the stream's lead (two periods: the measured planning time is zero on the manual
#: clock), and the first sample after it differs.
CRUISE_LATENCY = 3


@pytest.mark.parametrize('method', METHODS)
def test_latency_from_request_to_the_first_changed_setpoint(method, manual_clock):
    pl = planner(method)
    stream = cruising_stream(method, manual_clock, 0.1)
    cruising = stream.move
    stream.velocity(0.2, pl)
    assert first_change(stream, manual_clock, cruising) <= CRUISE_LATENCY
    # Mid-change: queued to the end of the change in progress, except for Ruckig.
    changing = stream.move
    for _ in range(25):  # 0.05 s into the change (sampled: a gap would be a stall)
        manual_clock.now += PERIOD
        stream.sample()
    now = manual_clock.now - stream._start
    stream.velocity(-0.1, pl)
    latency = first_change(stream, manual_clock, changing)
    end = pl.switch_time(changing, now + 2 * PERIOD)
    if method == 'ruckig':
        assert latency <= CRUISE_LATENCY
    else:
        assert end > now + 10 * PERIOD  # the change in progress had a while to go
        assert latency == pytest.approx((end - now) * RATE, abs=CRUISE_LATENCY)


def test_timeout_stops_the_assist_and_a_fresh_request_keeps_it_going(manual_clock):
    pl = planner('pic')
    stream = Stream(0.0, manual_clock, PERIOD)
    stream.velocity(0.2, pl)
    for _ in range(10):  # the operator repeats the request every 0.3 s: no stop
        manual_clock.now += 0.3
        stream.sample()
        assert stream.expire(0.5) is None
        assert stream.velocity(0.2, pl) is None  # the same request: no replanning
    cruise = stream.move
    assert cruise.cruising
    manual_clock.now += 0.49
    assert stream.expire(0.5) is None and stream.expire(0.0) is None
    manual_clock.now += 0.01
    stopped = stream.expire(0.5)
    assert stopped is not None and not stopped.cruising
    assert stopped.end_velocity == pytest.approx(0.0, abs=1e-9)
    assert stream.expire(0.5) is None  # once


def test_goals_and_requests_take_over_from_each_other(manual_clock):
    pl = planner('pic')
    stream = cruising_stream('pic', manual_clock, 0.2)
    cruise = stream.move
    # A goal during the cruise: planned from the cruise state at once (modes at rest).
    t = manual_clock.now - stream._start + 2 * PERIOD
    to_goal = stream.go(1.5, pl)
    assert to_goal.end_position == 1.5 and not to_goal.cruising
    probe = np.linspace(0.0, t, 200)
    for x, y in zip(cruise.sample(probe), to_goal.sample(probe), strict=True):
        np.testing.assert_array_equal(x, y)
    assert stream.expire(1e-9) is None  # a goal is no assist: no timeout
    # A request during the goal move takes over from the next switch, and times out.
    manual_clock.now += 0.1
    again = stream.velocity(-0.1, pl)
    assert again.cruising and again.end_velocity == pytest.approx(-0.1, abs=1e-12)
    manual_clock.now += 1.0
    assert stream.expire(0.5) is not None


@pytest.mark.parametrize('method', ['torb', 'zvd'])
def test_a_goal_during_an_impulse_shaped_cruise_stops_first(method, manual_clock):
    pl = planner(method)
    stream = cruising_stream(method, manual_clock, 0.2)
    cruise = stream.move
    t = manual_clock.now - stream._start + 2 * PERIOD
    final = stream.go(-0.5, pl)
    stop = pl.stop(cruise, t)
    n = len(stop.segments)
    assert final.segments[:n] == stop.segments and final.end_position == -0.5
    assert stop.end_velocity == pytest.approx(0.0, abs=1e-12)
    if method in IMPULSE:
        assert np.max(move_residual(final, CFG.modes, 0.2)) <= 1e-9


def test_the_latest_request_wins_and_nothing_builds_up(manual_clock):
    pl = planner('wic')
    stream = Stream(0.0, manual_clock, PERIOD)
    stream.velocity(0.3, pl)
    rng = np.random.default_rng(5)
    for v in rng.uniform(-0.3, 0.3, 100):  # during the first change: all queued
        manual_clock.now += 0.002
        stream.sample()
        stream.velocity(float(v), pl)
    move = stream.move
    assert len(move.segments) <= 3  # the change in progress, then one change (or two)
    assert move.end_velocity == pytest.approx(v, abs=1e-12)


def test_an_open_cruise_is_unbounded_in_its_direction_only():
    pl = planner('pic')
    move = pl.change_velocity(Move.rest(0.0), 0.0, -0.1)
    assert move.extent() == (-math.inf, 0.0)
    later = move.duration + 2.0
    assert move.extent(later) == (-math.inf, move.at(later)[0])
