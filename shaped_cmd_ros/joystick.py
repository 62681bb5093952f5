"""A scripted joystick for the operator assist: timed requests, and the swing after each change.

A script is a sequence of :class:`Request`: from its time on, the joystick holds a velocity
(sent again every :data:`REPEAT`, as a joystick driver repeats a held axis), or falls
silent (``velocity`` None: no requests at all, so the shaper's ``velocity_timeout`` stops
the motion, as for a joystick that disconnects). :func:`changes` cuts the record of a run
(:class:`JoystickRun`) into the changes that the requests and the timeout caused: for
each, the latency from the request to the first setpoint that differs from the state held
before it, the end of the change (the first setpoint after the last one with a non-zero
acceleration) and the swing max |theta_i| over every cable from that end to the start of
the next change. ROS-free; the closed-loop run is :func:`shaped_cmd_ros.harness.
run_joystick`, and :func:`simulate_joystick` its offline twin (deterministic: the real
:class:`~shaped_cmd_ros.stream.Stream` on a manual clock, its samples through
:meth:`~shaped_cmd_ros.plant.drive.Plant.simulate`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from .plant.pendulum import split_state
from .runs import swing_after
from .stream import VELOCITY_CHECK_PERIOD, Stream


@dataclass(frozen=True)
class Request:
    """One step of a joystick script.

    Attributes
    ----------
    time : float
        From the start of the script [s].
    velocity : float or None
        Held from ``time`` on [m/s]; None: silence, no request until the next step.
    label : str
        Name of the step in the table.

    """

    time: float
    velocity: float | None
    label: str


#: The default script, timed for the quintuple rig (config/quintuple_pendulum.yaml): the
#: PIC and WIC change the velocity in one command length (1.09 and 1.11 s; a reversal,
#: through rest, in two), and every change is followed by more than one period of the
#: slowest mode (4.71 rad/s: 1.33 s) before the next one; so is the timeout's stop (0.5 s
#: of silence, checked every 0.05 s). The last request cruises until the stop at the upper
#: limit of :data:`LIMITS`, which the shaper starts by itself.
SCRIPT = (
    Request(0.0, 0.15, 'start'),
    Request(2.45, 0.3, 'speed up'),
    Request(4.9, -0.2, 'reversal'),
    Request(8.45, 0.0, 'release'),
    Request(10.9, 0.2, 'restart'),
    Request(12.85, None, 'silence'),
    Request(15.9, 0.3, 'to the limit'),
)
#: position_limits of the default script's run, relative to initial_position [m]: the
#: script reaches about 1.1 m before its last request (PIC 1.08 m, TORB 0.95 m), which
#: stops at 1.6 m.
LIMITS = (-0.5, 1.6)
#: Period at which a held request is sent again [s] (joy_node's autorepeat of 20 Hz).
REPEAT = 0.05
# Slack on REPEAT [s], so that on a grid of whole steps a repeat is due at its step.
_REPEAT_SLACK = 1e-9
#: Record kept after the stop at the limit [s]: over one period of the slowest mode.
FINAL_WINDOW = 1.4
#: Label of the timeout's stop in :func:`changes` (the step of a silence).
TIMEOUT = 'timeout'
#: Longest simulated time [s] beyond the script and the window for the last motion to end.
SIMULATE_LIMIT = 120.0


def check_script(script, timeout: float) -> None:
    """Raise ValueError with the reason if ``script`` cannot run with ``timeout`` [s].

    The times must start at 0 and increase, every velocity be finite or None, the last
    step be a request (it drives into the limit) and a silence needs a timeout that ends
    before the next step.
    """
    times = [r.time for r in script]
    if not script or times[0] != 0.0 or not all(math.isfinite(t) for t in times) or \
            any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise ValueError(f'joystick script: times must start at 0 s and increase, got {times}')
    if any(r.velocity is not None and not math.isfinite(r.velocity) for r in script):
        raise ValueError('joystick script: a velocity that is not finite')
    if script[-1].velocity in (None, 0.0):
        raise ValueError('joystick script: the last step must request a velocity (towards '
                         'a limit)')
    for r, after in zip(script, script[1:], strict=False):
        if r.velocity is None and not 0.0 < timeout < after.time - r.time:
            raise ValueError(f'joystick script: the silence at {r.time:g} s needs a '
                             f'velocity_timeout in (0, {after.time - r.time:g}) s, got '
                             f'{timeout:g} s')


def due(script, elapsed: float, sent: tuple) -> tuple[int, float] | None:
    """Return (step, velocity) of the request due at ``elapsed`` [s] into ``script``, or None.

    ``sent`` is (step, elapsed) of the latest request sent, (-1, -inf) before any: a
    step's velocity is due when its time comes, then every :data:`REPEAT` while held;
    nothing in a silence or before the first step.
    """
    step = bisect.bisect_right([r.time for r in script], elapsed) - 1
    if step < 0 or script[step].velocity is None:
        return None
    if step == sent[0] and elapsed - sent[1] < REPEAT - _REPEAT_SLACK:
        return None
    return step, float(script[step].velocity)


@dataclass(frozen=True)
class JoystickRun:
    """The record of one scripted joystick run; every time from the script's start [s].

    Attributes
    ----------
    method : str
        The shaper's method.
    script : tuple of Request
        What the joystick did.
    timeout : float
        The shaper's velocity_timeout [s].
    limits : tuple
        The shaper's position_limits (min, max) [m].
    requests : numpy.ndarray
        (M, 2): time each velocity_command was sent, and its velocity [m/s].
    setpoints : numpy.ndarray
        (K, 4): time each setpoint came, p [m], v [m/s], a [m/s^2].
    t : numpy.ndarray
        (L,) time that each joint_states message simulates.
    position, velocity : numpy.ndarray
        (L,) trolley position [m] and velocity [m/s].
    theta : numpy.ndarray
        (L, N) cable angles [rad], top to bottom.
    left_out : float
        Stall time that the shared clock left out [s].

    """

    method: str
    script: tuple
    timeout: float
    limits: tuple
    requests: np.ndarray
    setpoints: np.ndarray
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    theta: np.ndarray
    left_out: float


@dataclass(frozen=True)
class Change:
    """One velocity change of a joystick run, and the swing after it.

    Attributes
    ----------
    label : str
        The script's step, or :data:`TIMEOUT` for the stop after a silence.
    request : float or None
        Velocity requested [m/s]; None for the timeout's stop.
    start : float
        When the request was first sent, or the timeout fell due (the last request
        before the silence plus velocity_timeout) [s].
    latency : float
        From ``start`` to the first setpoint that differs from the state held before
        [s]; nan if none did before the next change.
    end : float
        End of the change: the first setpoint after the last one with a non-zero
        acceleration before the next change [s] (``start`` if none accelerated,
        ``until`` if it was still accelerating then).
    until : float
        End of the swing window: the next change's start, or the end of the record [s].
    swing : float
        Max |theta_i| over every cable for ``end <= t <= until`` [rad]; nan if the
        change had not ended by ``until`` (a script not timed for the method).

    """

    label: str
    request: float | None
    start: float
    latency: float
    end: float
    until: float
    swing: float


def _starts(run: JoystickRun) -> list[tuple[str, float | None, float]]:
    """Return (label, velocity, start [s]) of each change the script caused."""
    sent = run.requests[:, 0]
    starts = []
    for r in run.script:
        if r.velocity is None:
            before = sent[sent < r.time]
            if before.size:
                starts.append((TIMEOUT, None, float(before[-1]) + run.timeout))
            continue
        after = sent[sent >= r.time]
        if after.size:
            starts.append((r.label, r.velocity, float(after[0])))
    return starts


def changes(run: JoystickRun) -> list[Change]:
    """Return every change of ``run`` with its latency, end and swing (see :class:`Change`).

    The setpoint held before a change is the last one at or before its start; a change
    is seen in the first later setpoint whose velocity differs or whose acceleration is
    not zero (every step of the default script comes at rest or in a cruise).
    """
    starts = _starts(run)
    sp = run.setpoints
    result = []
    for k, (label, velocity, start) in enumerate(starts):
        until = starts[k + 1][2] if k + 1 < len(starts) else float(run.t[-1])
        before = sp[sp[:, 0] <= start]
        held = before[-1, 2] if before.size else 0.0
        inside = sp[(sp[:, 0] > start) & (sp[:, 0] < until)]
        changed = np.flatnonzero((inside[:, 2] != held) | (inside[:, 3] != 0.0))
        latency = float(inside[changed[0], 0]) - start if changed.size else math.nan
        accelerating = np.flatnonzero(inside[:, 3] != 0.0)
        if not accelerating.size:
            end = start
        elif accelerating[-1] + 1 < len(inside):
            end = float(inside[accelerating[-1] + 1, 0])
        else:  # still changing when the next change began: no window to measure
            end = until
        swing = swing_after(run.t, run.theta, end, until - end) if end < until else math.nan
        result.append(Change(label, velocity, start, latency, end, until, swing))
    return result


def limit_ahead(run: JoystickRun) -> float:
    """Return the position limit [m] that the script's last request drives towards."""
    return run.limits[1] if run.script[-1].velocity > 0.0 else run.limits[0]


def past_limit(run: JoystickRun, position: float) -> float:
    """Return how far ``position`` [m] lies past the limit ahead [m] (< 0: short of it)."""
    direction = 1.0 if run.script[-1].velocity > 0.0 else -1.0
    return direction * (position - limit_ahead(run))


def simulate_joystick(plant, planner, cfg, script=SCRIPT, window: float = FINAL_WINDOW,
                      check_period: float = VELOCITY_CHECK_PERIOD,
                      rate: float = 1000.0) -> JoystickRun:
    """Return the offline twin of a closed-loop joystick run: deterministic, no ROS.

    The requests of :func:`due` go to a :class:`~shaped_cmd_ros.stream.Stream` on a
    manual clock as the node hands them over (``Stream.velocity``), with
    ``Stream.expire`` every ``check_period`` (the node's timer), and
    the stream is sampled at ``rate`` (the plant's): those samples drive
    :meth:`~shaped_cmd_ros.plant.drive.Plant.simulate`. The record ends ``window`` after
    the last request's motion has come to rest.

    Parameters
    ----------
    plant : Plant
        The plant with its drive, at rest at ``cfg.initial_position``.
    planner : Planner
        The planner of ``cfg``.
    cfg : ShaperConfig
        The shaper's parameters: ``position_limits`` set, ``velocity_timeout`` that the
        script's silences outlast.
    script : tuple of Request
        The joystick's steps.
    window : float
        Time simulated after the last motion has come to rest [s].
    check_period : float
        Period of the timeout check [s].
    rate : float
        Sample rate of the stream and of the record [Hz].

    Raises
    ------
    ValueError
        A script that cannot run, or no position_limits.
    RuntimeError
        If the last motion has not ended :data:`SIMULATE_LIMIT` after the script.

    """
    check_script(script, cfg.velocity_timeout)
    if not cfg.position_limits:
        raise ValueError('simulate_joystick: the shaper needs position_limits')
    clock = [0.0]
    stream = Stream(cfg.initial_position, lambda: clock[0], 1.0 / cfg.sample_rate)
    check = max(1, round(check_period * rate))
    sent, requests, rows, moved = (-1, -math.inf), [], [], None
    last = script[-1].time
    k = 0
    while True:
        t = clock[0] = k / rate  # from the step count: no sum of rounded steps
        request = due(script, t, sent)
        if request is not None:
            stream.velocity(request[1], planner, cfg.position_limits)
            sent = request[0], t
            requests.append((t, request[1]))
        if k % check == 0:
            stream.expire(cfg.velocity_timeout)
        sp, _ = stream.sample()
        rows.append((t, sp.position, sp.velocity, sp.acceleration))
        if t > last and sp.time_from_start > 0.0:
            moved = t
        elif moved is not None and t >= moved + window:
            break
        if t > last + window + SIMULATE_LIMIT:
            raise RuntimeError(f"simulate_joystick: the last request's motion did not end "
                               f'within {SIMULATE_LIMIT:g} s')
        k += 1
    setpoints = np.array(rows)
    x, xdot, theta, _ = split_state(plant.pendulum, plant.simulate(*setpoints.T))
    return JoystickRun(cfg.method, tuple(script), cfg.velocity_timeout,
                       tuple(cfg.position_limits), np.array(requests), setpoints,
                       setpoints[:, 0], x, xdot, theta, 0.0)
