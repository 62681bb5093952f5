"""The nodes' health bookkeeping without ROS: periods, levels, throttled reports."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from shaped_cmd_ros.health import (
    ERROR,
    OK,
    RATE_MARGIN,
    WARN,
    Deltas,
    Throttle,
    per_second,
    simulation_report,
    stream_report,
)


def test_deltas_are_the_increments_of_each_period():
    deltas = Deltas(10.0)
    assert deltas(11.0, ticks=500, stalls=0) == (1.0, {'ticks': 500, 'stalls': 0})
    assert deltas(11.5, ticks=740, stalls=2) == (0.5, {'ticks': 240, 'stalls': 2})
    assert deltas(11.5, ticks=740, stalls=2) == (0.0, {'ticks': 0, 'stalls': 0})
    assert per_second(240, 0.5) == 480.0 and per_second(3, 0.0) is None


@given(st.floats(1.0, 1e5), st.floats(0.0, 2.0))
def test_the_stream_warns_below_the_margin_only(nominal, share):
    report = stream_report(share * nominal, nominal, 0)
    assert report.level == (WARN if share < RATE_MARGIN else OK)
    assert f'{share * nominal:.1f} Hz' in report.message


def test_stream_levels_refusals_and_design_failures():
    assert stream_report(500.0, 500.0, 0) == stream_report(500.0, 500.0, 0, '')
    assert stream_report(500.0, 500.0, 0).level == OK
    assert stream_report(None, 500.0, 0).level == OK  # a paused clock: no rate to judge
    refused = stream_report(500.0, 500.0, 2)
    assert refused.level == WARN and refused.message == '2 goals refused'
    both = stream_report(450.0, 500.0, 1)
    assert both.level == WARN and both.message.endswith('; 1 goal refused')
    failed = stream_report(400.0, 500.0, 3, 'command_length 0.8 s needs 1.2 m/s^2')
    assert failed == type(failed)(ERROR, 'design failed: command_length 0.8 s needs 1.2 m/s^2')


def test_simulation_levels():
    assert simulation_report(1.0, 0, False).level == OK
    assert simulation_report(None, 0, False).message == 'paused clock'
    stalled = simulation_report(0.95, 1, False)
    assert stalled.level == WARN and 'real-time factor 0.950' in stalled.message
    assert simulation_report(0.98, 0, False).level == WARN  # below the margin alone
    assert simulation_report(1.0, 0, True).message == 'no setpoints: the trolley coasts'


def test_throttle_reports_the_first_event_then_once_per_period_with_counts():
    throttle = Throttle(10.0)
    assert throttle.add(0.0, 0.013) == (1, 0.013, 0.013)
    assert throttle.add(1.0, 0.02) is None and throttle.add(9.9, 0.01) is None
    assert throttle.flush(9.99) is None  # not yet due
    assert throttle.add(10.5, 0.005) == (3, pytest.approx(0.035), 0.02)
    assert throttle.flush(30.0) is None  # nothing pending
    assert throttle.add(12.0) is None  # within the period of the last report
    assert throttle.flush(20.5) == (1, 0.0, 0.0)
    with pytest.raises(ValueError, match='period'):
        Throttle(0.0)


@given(st.lists(st.floats(0.0, 5.0), min_size=1, max_size=50))
def test_throttle_loses_no_event_and_keeps_its_period(gaps):
    throttle, now, reported, times = Throttle(10.0), 0.0, 0, []
    for gap in gaps:
        now += gap
        out = throttle.add(now, 1.0)
        if out:
            reported += out[0]
            times.append(now)
    # A period after the last event (and a hair: now + 10.0 - now can round below 10.0).
    out = throttle.flush(now + 10.0 + 1e-9)
    reported += out[0] if out else 0
    assert reported == len(gaps)
    assert all(b - a >= 10.0 for a, b in zip(times, times[1:], strict=False))
