"""Health of the nodes, ROS-free: rates over a reporting period, levels, throttled reports.

The nodes publish ``/diagnostics`` once a second (:mod:`shaped_cmd_ros.nodes.shaper`,
:mod:`shaped_cmd_ros.nodes.plant`); what goes into a report is decided here, from
counters that the nodes keep and the clock time between two reports, so that the levels
are tested without ROS and without real time.

Levels are those of ``diagnostic_msgs/DiagnosticStatus``: :data:`OK`, :data:`WARN`,
:data:`ERROR`.
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2
#: Share of the nominal rate below which a stream or a simulation reports WARN: one
#: sample lost in a hundred, far more than the jitter of a healthy timer loses (none, as
#: the timer keeps its phase), far less than a stall of a tenth of a second.
RATE_MARGIN = 0.99


@dataclass(frozen=True)
class Report:
    """One status: level (:data:`OK`, :data:`WARN` or :data:`ERROR`) and its message."""

    level: int
    message: str


class Deltas:
    """Increments of ever-growing counters between two reports.

    ``deltas(now, ticks=n, stalls=k)`` returns the clock time since the previous call [s]
    and ``{name: increment}``; a counter seen for the first time counts from 0.
    """

    def __init__(self, now: float):
        self._last_time = now
        self._last = {}

    def __call__(self, now: float, **counters) -> tuple[float, dict]:
        """Return (elapsed [s], increments) since the previous call, and start a new period."""
        elapsed, self._last_time = now - self._last_time, now
        increments = {k: v - self._last.get(k, 0) for k, v in counters.items()}
        self._last.update(counters)
        return elapsed, increments


def per_second(count: float, elapsed: float) -> float | None:
    """Return count / elapsed, or None when no time has passed (a paused clock)."""
    return count / elapsed if elapsed > 0.0 else None


def stream_report(rate: float | None, nominal: float, refused: int,
                  design_failure: str = '') -> Report:
    """Return the level of the shaper's stream over one period.

    Parameters
    ----------
    rate : float or None
        Setpoints published per second of the stream's clock over the period [Hz]; None
        when its clock did not advance (simulated time paused): no rate to judge.
    nominal : float
        ``sample_rate`` [Hz].
    refused : int
        Goals refused during the period.
    design_failure : str
        Why the latest design of the period failed ('' if none failed): ERROR.

    """
    if design_failure:
        return Report(ERROR, f'design failed: {design_failure}')
    problems = []
    if rate is not None and rate < RATE_MARGIN * nominal:
        problems.append(f'streaming at {rate:.1f} Hz, below {100 * RATE_MARGIN:g} % of '
                        f'{nominal:g} Hz')
    if refused:
        problems.append(f"{refused} goal{'s' if refused > 1 else ''} refused")
    if problems:
        return Report(WARN, '; '.join(problems))
    return Report(OK, 'paused clock' if rate is None else f'streaming at {rate:.1f} Hz')


def simulation_report(real_time_factor: float | None, stalls: int, input_lost: bool) -> Report:
    """Return the level of the plant's simulation over one period.

    Parameters
    ----------
    real_time_factor : float or None
        Simulated time over clock time during the period; None for a paused clock.
    stalls : int
        Callbacks of the period that came so late that steps were dropped.
    input_lost : bool
        The setpoints have timed out (the trolley coasts).

    """
    problems = []
    if stalls or (real_time_factor is not None and real_time_factor < RATE_MARGIN):
        rtf = '-' if real_time_factor is None else f'{real_time_factor:.3f}'
        problems.append(f'{stalls} stall{"s" if stalls != 1 else ""} (real-time factor {rtf})')
    if input_lost:
        problems.append('no setpoints: the trolley coasts')
    if problems:
        return Report(WARN, '; '.join(problems))
    if real_time_factor is None:
        return Report(OK, 'paused clock')
    return Report(OK, f'real-time factor {real_time_factor:.3f}')


class Throttle:
    """Lets a report of repeated events through at most once per ``period`` seconds.

    The first event is reported at once; later ones are counted, with an amount each
    (the length of a stall, say), and reported together by the first event, or
    :meth:`flush`, at least ``period`` after the previous report.

    Parameters
    ----------
    period : float
        Shortest time between two reports [s], > 0.

    """

    def __init__(self, period: float):
        if not period > 0.0:
            raise ValueError(f'period: must be > 0 s, got {period!r}')
        self.period = period
        self._last = None  # clock time of the latest report [s]
        self._count, self._total, self._largest = 0, 0.0, 0.0

    def add(self, now: float, amount: float = 0.0) -> tuple[int, float, float] | None:
        """Count one event; return (events, total, largest amount) if a report is due."""
        self._count += 1
        self._total += amount
        self._largest = max(self._largest, amount)
        return self.flush(now)

    def flush(self, now: float) -> tuple[int, float, float] | None:
        """Return (events, total, largest amount) counted since the last report if due."""
        if not self._count or (self._last is not None and now - self._last < self.period):
            return None
        out = (self._count, self._total, self._largest)
        self._last = now
        self._count, self._total, self._largest = 0, 0.0, 0.0
        return out
