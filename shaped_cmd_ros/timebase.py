"""The time base of a streamed move: its t = 0 on the clock, shifted past stalls.

One policy for every setpoint stream (the one-axis :class:`~shaped_cmd_ros.stream.Stream`
and the two-axis :class:`~shaped_cmd_ros.stream_xy.XYStream`): a sample is the move's
value at the present, except after a stall of the stream itself, which pauses the move
instead of letting it jump.
"""

from __future__ import annotations

#: Gap between two samples of a move, in sample periods, beyond which the stream counts
#: a stall of its own thread and shifts the move's time base (see :meth:`TimeBase.time`).
#: Timer jitter on a busy machine stays well below (p99 about one period).
STALL_PERIODS = 5


class TimeBase:
    """The clock time of the current move's t = 0, and the stalls of its samples.

    Not thread-safe: the stream that owns it calls it under its own lock.

    Parameters
    ----------
    now : float
        Clock time of the first t = 0 [s].
    period : float
        Sample period [s].

    """

    def __init__(self, now: float, period: float):
        self.start = now
        self.period = period
        self._last_sample = None  # clock time of the latest sample of a move [s]
        #: Stalls of the stream (gaps beyond :data:`STALL_PERIODS`) and the time the
        #: moves were shifted by for them [s].
        self.stalls = 0
        self.stalled_time = 0.0

    def restart(self, now: float) -> None:
        """Put t = 0 at ``now`` [s], for a move that starts from rest."""
        self.start = now
        self._last_sample = None

    def advance(self, duration: float) -> None:
        """Put t = 0 ``duration`` [s] later: the next move starts where this one ended."""
        self.start += duration

    def rest(self) -> None:
        """Note a sample at rest: the time between moves is no stall."""
        self._last_sample = None

    def time(self, now: float) -> float:
        """Return the move's time [s] at clock time ``now``, rounded to nanoseconds.

        Rounded as ``time_from_start`` carries it, so that the published message is the
        move's exact value at the published time. When the stream was held up for more
        than :data:`STALL_PERIODS` periods since the previous sample of the move (a
        paused process, a starved thread), the time base is first shifted by the gap
        less one period, so the stream resumes one sample after where it stopped instead
        of jumping to where the move would be by now (0.15 m after a 0.5 s stall at
        cruise): a drive sees its setpoint pause, never jump.
        """
        if self._last_sample is not None and \
                now - self._last_sample > STALL_PERIODS * self.period:
            shift = now - self._last_sample - self.period
            self.start += shift
            self.stalls += 1
            self.stalled_time += shift
        self._last_sample = now
        return round((now - self.start) * 1e9) / 1e9


class StreamState:
    """What every stream reports of its state: the move, its planner, the stall counts.

    A stream keeps ``_move`` (the move in progress, or the rest held when idle),
    ``_moving``, ``_planner`` and ``_time`` (its :class:`TimeBase`).
    """

    @property
    def moving(self) -> bool:
        """Return True while a move is in progress."""
        return self._moving

    @property
    def move(self):
        """Return the move in progress (the rest of the held position when idle)."""
        return self._move

    @property
    def planner(self):
        """Return the planner of the move in progress, None when idle."""
        return self._planner if self._moving else None

    @property
    def stalls(self) -> int:
        """Return the stalls of the stream so far (gaps beyond :data:`STALL_PERIODS`)."""
        return self._time.stalls

    @property
    def stalled_time(self) -> float:
        """Return the time [s] the moves were shifted by for the stalls."""
        return self._time.stalled_time
