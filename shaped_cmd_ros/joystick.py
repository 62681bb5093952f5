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
run_joystick`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .runs import swing_after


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
#: script reaches about 1.2 m before its last request, which stops at 1.6 m.
LIMITS = (-0.5, 1.6)
#: Period at which a held request is sent again [s] (joy_node's autorepeat of 20 Hz).
REPEAT = 0.05
#: Record kept after the stop at the limit [s]: over one period of the slowest mode.
FINAL_WINDOW = 1.4
#: Label of the timeout's stop in :func:`changes` (the step of a silence).
TIMEOUT = 'timeout'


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
        acceleration before the next change [s] (``start`` if none accelerated).
    until : float
        End of the swing window: the next change's start, or the end of the record [s].
    swing : float
        Max |theta_i| over every cable for ``end <= t <= until`` [rad].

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
        else:
            end = until
        result.append(Change(label, velocity, start, latency, end, until,
                             swing_after(run.t, run.theta, end, until - end)))
    return result


def limit_ahead(run: JoystickRun) -> float:
    """Return the position limit [m] that the script's last request drives towards."""
    return run.limits[1] if run.script[-1].velocity > 0.0 else run.limits[0]


def past_limit(run: JoystickRun, position: float) -> float:
    """Return how far ``position`` [m] lies past the limit ahead [m] (< 0: short of it)."""
    direction = 1.0 if run.script[-1].velocity > 0.0 else -1.0
    return direction * (position - limit_ahead(run))
