"""The joystick record cut into changes: latency, end of each change, swing window; scripts.

A synthetic record with known answers: setpoints at 500 Hz of ramps and holds, cable
angles zero but for spikes placed inside each swing window (they must count) and inside
each change (they must not).
"""

import dataclasses
import math
import os

import installed
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.config import PlantConfig, ShaperConfig, load_params_file
from shaped_cmd_ros.joystick import (
    LIMITS,
    REPEAT,
    SCRIPT,
    TIMEOUT,
    JoystickRun,
    Request,
    changes,
    check_script,
    due,
    limit_ahead,
    past_limit,
    simulate_joystick,
)
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.plant.drive import plant_from_config
from shaped_cmd_ros.stream import FIRST_RETARGET_COST, LIMIT_TOLERANCE, VELOCITY_CHECK_PERIOD

SCRIPT_3 = (Request(0.0, 0.1, 'go'), Request(1.0, None, 'quiet'), Request(2.0, 0.2, 'on'))
TIMEOUT_S = 0.5
#: (start, end, velocity at the end) of each ramp [s, s, m/s]; holds in between.
RAMPS = ((0.004, 0.3, 0.1), (1.47, 1.8, 0.0), (2.006, 2.5, 0.2), (3.0, 3.3, 0.0))
#: (time [s], cable, angle [rad]) of the spikes: three in the windows, three in changes.
INSIDE = ((0.8, 0, 0.01), (1.9, 1, 0.02), (3.5, 0, 0.03))
DURING = ((0.2, 1, 0.5), (1.6, 0, 0.7), (2.3, 1, 0.9))


def velocity(t):
    """Return (v, a) of the ramps and holds at times t [s]."""
    v, a = np.zeros_like(t), np.zeros_like(t)
    before = 0.0
    for start, end, after in RAMPS:
        slope = (after - before) / (end - start)
        ramp = (t > start) & (t < end)
        v[ramp] = before + slope * (t[ramp] - start)
        a[ramp] = slope
        v[t >= end] = after  # exactly the held velocity, as a cruise samples it
        before = after
    return v, a


def synthetic(last_velocity=0.2):
    script = SCRIPT_3[:2] + (Request(2.0, last_velocity, 'on'),)
    sent = np.concatenate([np.arange(20) * 0.05, 2.0 + np.arange(30) * 0.05])
    requests = np.column_stack([sent, np.where(sent < 1.0, 0.1, last_velocity)])
    ts = 0.001 + 0.002 * np.arange(2000)  # setpoints come between the request times
    v, a = velocity(ts)
    setpoints = np.column_stack([ts, np.zeros_like(ts), v, a])
    t = 0.001 * np.arange(4001)
    theta = np.zeros((t.size, 2))
    for when, cable, angle in INSIDE + DURING:
        theta[np.argmin(np.abs(t - when)), cable] = -angle
    return JoystickRun('pic', script, TIMEOUT_S, (-1.0, 1.0), requests, setpoints, t,
                       np.zeros_like(t), np.zeros_like(t), theta, 0.0)


def test_changes_have_their_latency_end_window_and_swing():
    got = changes(synthetic())
    assert [c.label for c in got] == ['go', TIMEOUT, 'on']
    assert [c.request for c in got] == [0.1, None, 0.2]
    # The timeout falls due at the last request before the silence plus velocity_timeout.
    starts = [0.0, 0.95 + TIMEOUT_S, 2.0]
    # The first setpoint inside each ramp, and the first after it.
    first = [0.005, 1.471, 2.007]
    ends = [0.301, 1.801, 3.301]
    untils = [starts[1], starts[2], 4.0]
    for c, start, f, end, until, (_, _, angle) in zip(got, starts, first, ends, untils,
                                                      INSIDE, strict=True):
        assert c.start == pytest.approx(start, abs=1e-12)
        assert c.latency == pytest.approx(f - start, abs=1e-12)
        assert c.end == pytest.approx(end, abs=1e-12)
        assert c.until == pytest.approx(until, abs=1e-12)
        assert c.swing == angle  # the spike inside the window, not the larger ones outside


def test_a_change_still_going_when_the_next_begins_has_no_swing():
    run = synthetic()
    # The second ramp (the timeout's stop, 1.47 to 1.8 s) now runs past the next request.
    later = run.requests.copy()
    later[later[:, 0] >= 2.0, 0] -= 0.4
    script = run.script[:2] + (dataclasses.replace(run.script[2], time=1.6),)
    got = changes(dataclasses.replace(run, script=script, requests=later))
    assert got[1].end == got[1].until == pytest.approx(1.6, abs=1e-12)
    assert math.isnan(got[1].swing) and not math.isnan(got[0].swing)


def test_the_limit_ahead_is_that_of_the_last_request():
    ahead, behind = synthetic(0.2), synthetic(-0.2)
    assert limit_ahead(ahead) == 1.0 and limit_ahead(behind) == -1.0
    assert past_limit(ahead, 1.25) == pytest.approx(0.25)
    assert past_limit(behind, -1.25) == pytest.approx(0.25)
    assert past_limit(behind, 0.5) == pytest.approx(-1.5)


def test_the_default_script_runs_with_the_default_timeout():
    check_script(SCRIPT, 0.5)
    kinds = [r.velocity for r in SCRIPT]
    assert None in kinds and 0.0 in kinds  # a silence (the timeout) and a release
    assert any(a * b < 0.0 for a, b in zip(kinds[:2], kinds[1:3], strict=True))  # reversal


@pytest.mark.parametrize('script, timeout, words', [
    ((), 0.5, 'times must start at 0 s'),
    ((Request(0.5, 0.1, 'late'),), 0.5, 'times must start at 0 s'),
    ((Request(0.0, 0.1, 'a'), Request(0.0, 0.2, 'b')), 0.5, 'increase'),
    ((Request(0.0, float('nan'), 'a'),), 0.5, 'not finite'),
    ((Request(0.0, 0.1, 'a'), Request(1.0, 0.0, 'b')), 0.5, 'last step'),
    (SCRIPT_3, 0.0, 'needs a velocity_timeout in (0, 1) s'),
    (SCRIPT_3, 1.0, 'needs a velocity_timeout'),
])
def test_a_script_that_cannot_run_is_one_clear_error(script, timeout, words):
    with pytest.raises(ValueError, match=words.replace('(', r'\(').replace(')', r'\)')):
        check_script(script, timeout)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(1e-4, 0.2), min_size=1, max_size=300))
def test_a_held_request_repeats_every_repeat_and_a_silence_sends_none(gaps):
    script = (Request(0.0, 0.1, 'a'), Request(1.0, None, 'quiet'), Request(2.0, -0.1, 'b'))
    sent, out, times = (-1, -math.inf), [], np.cumsum(gaps)
    for elapsed in times:
        request = due(script, float(elapsed), sent)
        if request is not None:
            sent = request[0], float(elapsed)
            out.append((float(elapsed), *request))
    for t, step, velocity in out:
        assert not 1.0 <= t < 2.0  # the silence
        assert velocity == script[step].velocity and script[step].time <= t
    # A step is sent at the first call in it, then again whenever REPEAT has passed.
    for step, r in enumerate(script):
        end = script[step + 1].time if step + 1 < len(script) else math.inf
        calls = times[(times >= r.time) & (times < end)]
        got = [t for t, k, _ in out if k == step]
        if r.velocity is None or not calls.size:
            assert not got
            continue
        expected, last = [], -math.inf
        for t in calls:
            if t - last >= REPEAT - 1e-9:
                expected.append(float(t))
                last = t
        assert got == expected


QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
#: The twin's bounds on the quintuple rig: the PIC's swing after every change (0.0009 to
#: 0.011 deg measured: the nonlinearity of the swing during the changes, as offline for
#: one move), and as a share of the ramp's (0.006 to 0.028 % measured).
TWIN_SWING = 0.02  # [deg]
TWIN_SHARE = 0.1  # [%]


@pytest.fixture(scope='module')
def twins():
    values = load_params_file(QUINTUPLE, 'shaper')
    cfg = ShaperConfig.from_values(values, any_method=True)
    plant = plant_from_config(PlantConfig.from_values(load_params_file(QUINTUPLE, 'plant')))
    runs = {}
    for method in ('torb', 'pic'):
        shaper = dataclasses.replace(cfg.for_method(method), position_limits=LIMITS)
        runs[method] = simulate_joystick(plant, make_planner(shaper), shaper)
    return cfg, runs


def test_the_offline_twin_swings_a_fraction_of_the_ramp_and_stops_at_the_limit(twins):
    cfg, runs = twins
    ramp, pic = changes(runs['torb']), changes(runs['pic'])
    assert [c.label for c in pic] == [r.label if r.velocity is not None else TIMEOUT
                                      for r in SCRIPT]
    for r, s in zip(ramp, pic, strict=True):
        assert np.degrees(r.swing) > 1.0  # the ramp leaves the load swinging
        assert np.degrees(s.swing) < TWIN_SWING
        assert 100.0 * s.swing / r.swing < TWIN_SHARE
    period = 1.0 / cfg.sample_rate
    for method, run in runs.items():
        for k, c in enumerate(changes(run)):
            # From rest a request starts at once; during a motion it switches the stream's
            # lead after it: for the stream's first replanning twice its first guess of the
            # planning time, then twice the measured one (zero on the manual clock), at
            # least two sample periods. The timeout's stop first waits for the check. Plus
            # one record step.
            lead = (0.0 if k == 0 else 2 * FIRST_RETARGET_COST if k == 1
                    else 2 * period) + 1e-3
            wait = VELOCITY_CHECK_PERIOD if c.label == TIMEOUT else 0.0
            assert 0.0 < c.latency <= wait + lead + 1e-9, (method, c)
        # Never past the limit; at rest on it at the end.
        assert np.max(past_limit(run, run.setpoints[:, 1])) <= LIMIT_TOLERANCE
        assert np.max(past_limit(run, run.position)) <= LIMIT_TOLERANCE
        assert run.setpoints[-1, 1] == pytest.approx(LIMITS[1], abs=LIMIT_TOLERANCE)
        assert run.setpoints[-1, 2] == 0.0
