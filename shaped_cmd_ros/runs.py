"""One move of the plant and its figures of merit, in closed loop or simulated offline.

A :class:`Run` is what :func:`~shaped_cmd_ros.harness.run_move` records from the real
nodes; :func:`simulate_run` is its offline twin, deterministic: the same planned move,
sampled at the plant's rate, through :meth:`~shaped_cmd_ros.plant.drive.Plant.simulate`
(no setpoint stream, no timing jitter). Both measure the swing left after the stop the
same way (:func:`swing_after`). ROS-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .analysis import sample_times
from .plant.drive import Plant
from .plant.pendulum import split_state


@dataclass(frozen=True)
class Run:
    """One move of the plant: in closed loop as the plant reported it, or simulated.

    Attributes
    ----------
    method : str
        The shaper's method.
    move_time : float
        Duration of the planned move [s].
    t : numpy.ndarray
        (K,) time from the start of the move [s] (``header.stamp`` of joint_states in
        the closed loop).
    position : numpy.ndarray
        (K,) trolley position [m].
    theta : numpy.ndarray
        (K, N) cable angles [rad], top to bottom.
    peak_acceleration : float
        Largest |acceleration| of the setpoints the plant received [m/s^2], or of the
        trajectory points (input ``trajectory``): the input of the pendulum (the
        trolley's recorded velocity also holds the ideal drive's corrections onto each
        setpoint, which the pendulum never feels).
    swing : float
        Max |theta_i| over every cable and over the window after the move [rad].
    window : float
        Length of that window [s].
    left_out : float
        Stall time that the shared clock left out [s] (0 when the machine kept up, and
        offline).
    input : str
        What the plant followed: ``setpoint`` or ``trajectory`` (offline: the exact move
        sampled at the plant's rate, ``setpoint``).

    """

    method: str
    move_time: float
    t: np.ndarray
    position: np.ndarray
    theta: np.ndarray
    peak_acceleration: float
    swing: float
    window: float
    left_out: float
    input: str = 'setpoint'


def swing_after(t, theta, start: float, window: float) -> float:
    """Return max |theta| [rad] over all cables for ``start <= t <= start + window``.

    Parameters
    ----------
    t : array_like
        (K,) sample times [s].
    theta : array_like
        (K, N) cable angles [rad].
    start, window : float
        Start and length of the window [s].

    """
    t = np.asarray(t)
    inside = (t >= start) & (t <= start + window)
    return float(np.max(np.abs(np.asarray(theta)[inside]))) if np.any(inside) else np.nan


def simulate_run(plant: Plant, method: str, planner, start: float, goal: float,
                 window: float, rate: float = 1000.0) -> Run:
    """Simulate one move on the plant model, at rest at ``start`` before it.

    Parameters
    ----------
    plant : Plant
        The plant with its drive.
    method : str
        Label of the run (the shaper's method).
    planner : Planner
        Plans the move from ``start`` to ``goal``.
    start, goal : float
        Start and target position [m].
    window : float
        Time simulated after the end of the move, over which the swing is measured [s].
    rate : float
        Sample rate of the setpoint and of the record [Hz]; the plant's 1 kHz by default.

    Returns
    -------
    Run
        The record from t = 0 (the start of the move) to the end of the window.

    """
    move = planner.plan(start, goal)
    t = sample_times(move.duration + window, rate)
    p, v, a = move.sample(t)
    x, _, theta, _ = split_state(plant.pendulum, plant.simulate(t, p, v, a))
    return Run(method, move.duration, t, x, theta, float(np.max(np.abs(a))),
               swing_after(t, theta, move.duration, window), window, 0.0)
