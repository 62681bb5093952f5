"""Two-axis figures of merit: the path's deviation from the straight line, and the swing.

ROS-free, shared by ``design --goal-xy`` and the two-axis demo:

* :func:`line_deviation`: the trolley path's largest distance from the straight line
  through start and goal, from the planned move, to a stated bound;
* :func:`across_line`, :func:`swing_after_xy`: the same measures on recorded arrays (a
  simulated or a closed-loop run);
* :func:`design_swing`: what the design alone knows of the swing, the response of its
  modes (no pendulum);
* :func:`simulate_xy_run`: a move on a :class:`~.plant.pendulum.Pendulum` in both planes,
  offline (two planar pendulums under the ideal drive, as plant_node), with the load's
  deviation and the swing after the stop; :func:`measure_xy` takes the same figures of a
  record (the closed loop's, :func:`~shaped_cmd_ros.harness.run_move_xy`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .analysis import move_figures, sample_times
from .modes import Modes
from .move import Move, ShapedSegment
from .plant.drive import Plant
from .plant.pendulum import Pendulum, split_state
from .plant.xy import load_position
from .residual import modal_response
from .runs import swing_after

#: Default bound [m] on how much of the trolley's deviation the grid of
#: :func:`line_deviation` may miss.
DEVIATION_TOLERANCE = 1e-9
#: Most samples :func:`line_deviation` takes; a longer move gets a coarser grid and
#: reports the larger bound.
MAX_DEVIATION_SAMPLES = 2_000_000
#: The design's swing is shown for this many periods of its lowest mode after the stop.
DESIGN_WINDOW_PERIODS = 3.0


def across_line(points, start, goal) -> np.ndarray:
    """Return the distance [m] of each point from the straight line through start and goal.

    Parameters
    ----------
    points : array_like
        (..., 2) positions (x, y) [m].
    start, goal : array_like
        (x, y) [m]; where they coincide the distance is the one from ``start``.

    Returns
    -------
    numpy.ndarray
        (...) distances [m], >= 0.

    """
    d = np.asarray(points, dtype=float) - np.asarray(start, dtype=float)
    line = np.subtract(goal, start, dtype=float)
    length = math.hypot(*line)
    if length == 0.0:
        return np.hypot(d[..., 0], d[..., 1])
    u = line / length
    return np.abs(d[..., 0] * u[1] - d[..., 1] * u[0])


def peak_acceleration(move: Move) -> float:
    """Return max |a| [m/s^2] of a move from its segments' closed forms, exactly.

    A shaped segment's peak is ``|dv| / tau max|g|``; a polynomial one's lies at an end
    or where its derivative vanishes.
    """
    peak = 0.0
    for seg in move.segments:
        if isinstance(seg, ShapedSegment):
            peak = max(peak, abs(seg.dv) / seg.duration * seg.shape.peak())
            continue
        c = np.asarray(seg.coeffs, dtype=float)
        t = np.concatenate([[0.0, seg.duration], np.polynomial.polynomial.polyroots(
            np.polynomial.polynomial.polyder(c)).real if c.size > 2 else []])
        t = t[(t >= 0.0) & (t <= seg.duration)]
        peak = max(peak, float(np.max(np.abs(np.polynomial.polynomial.polyval(t, c)))))
    return peak


@dataclass(frozen=True)
class Deviation:
    """The largest distance of a path from its start-goal line.

    Attributes
    ----------
    value : float
        The largest distance found [m].
    time : float
        When [s].
    bound : float
        The most by which the true largest distance can exceed ``value`` [m].

    """

    value: float
    time: float
    bound: float


def line_deviation(move, tolerance: float = DEVIATION_TOLERANCE) -> Deviation:
    """Return the largest distance of the trolley path of ``move`` from its straight line.

    Parameters
    ----------
    move : XYMove
        A two-axis move (:mod:`.planners.xy`) from rest at its start to rest at its goal.
    tolerance : float
        The bound [m] to reach, > 0.

    Raises
    ------
    ValueError
        A move that is not at rest and ends where it starts (no planner makes one: from
        start to start each plans the empty move, whose deviation is 0).

    Notes
    -----
    The distance d(t) across the line is sampled on a uniform grid of step h plus every
    segment end of both axes. Between those ends the path is smooth and d is C^1
    everywhere, so at an interior largest |d| (where d' = 0) the nearest grid point on
    the same piece is within h / 2 and below it by at most ``A h^2 / 8``, with
    ``A = |u_y| max|a_x| + |u_x| max|a_y|`` >= max|d''| (u the line's direction, the
    peaks from :func:`peak_acceleration`, exact). h is chosen for ``A h^2 / 8 <=
    tolerance``, with at most :data:`MAX_DEVIATION_SAMPLES` samples; ``bound`` is the
    bound reached.

    """
    start = np.array([move.x.position, move.y.position])
    goal = np.array([move.x.end_position, move.y.end_position])
    duration = move.duration
    if duration == 0.0:
        return Deviation(0.0, 0.0, 0.0)
    line = goal - start
    length = math.hypot(*line)
    if length == 0.0:
        raise ValueError('line_deviation: the move ends where it starts: no line to deviate '
                         'from')
    u = line / length
    curvature = abs(u[1]) * peak_acceleration(move.x) + abs(u[0]) * peak_acceleration(move.y)
    steps = (math.ceil(duration / math.sqrt(8.0 * tolerance / curvature))
             if curvature > 0.0 else 1)
    steps = min(max(steps, 1), MAX_DEVIATION_SAMPLES)
    h = duration / steps
    t = np.unique(np.concatenate([np.linspace(0.0, duration, steps + 1), move.x.starts,
                                  move.y.starts]))
    d = across_line(move.sample(t)[0], start, goal)
    k = int(np.argmax(d))
    return Deviation(float(d[k]), float(t[k]), float(curvature * h * h / 8.0))


def swing_after_xy(t, phi, psi, start: float, window: float) -> tuple[float, float]:
    """Return the largest |angle| [rad] of each plane (x, y) in the window after ``start``.

    ``phi``, ``psi`` are (K, N) angles of the x and the y plane (see
    :func:`.runs.swing_after`, which measures each).
    """
    return swing_after(t, phi, start, window), swing_after(t, psi, start, window)


def axis_summary(move: Move, modes: Modes, rate: float, max_velocity: float,
                 max_acceleration: float) -> dict:
    """Return one axis's figures of a move sampled at ``rate`` [Hz].

    ``residual_percent`` is the worst design mode's residual after the axis's move, in %
    of what an unshaped velocity step of its cruise speed leaves (the README's measure;
    the signal held between samples, as :func:`.analysis.summarize` takes it).
    """
    f = move_figures(move, modes, rate)
    return {
        'start': f['start'],
        'goal': f['goal'],
        'distance': f['distance'],
        'move_time': f['move_time'],
        'peak_acceleration': f['peak_acceleration'],
        'max_acceleration': max_acceleration,
        'peak_velocity': f['peak_velocity'],
        'max_velocity': max_velocity,
        'cruise_velocity': f['cruise_velocity'],
        'residual_percent': f['residual_percent'],
    }


def xy_summary(planner, move, cfg) -> dict:
    """Return the design summary of a two-axis move (``design --goal-xy``).

    Parameters
    ----------
    planner : XYPlanner or PerAxisPlanner
        The planner of ``move``.
    move : XYMove
        The move.
    cfg : XYShaperConfig
        The configuration: modes, limits and sample rate of each axis.

    """
    dev = line_deviation(move)
    axes = {name: axis_summary(m, c.modes, c.sample_rate, c.max_velocity, c.max_acceleration)
            for name, m, c in zip(('x', 'y'), (move.x, move.y), cfg.axes, strict=True)}
    start = [axes['x']['start'], axes['y']['start']]
    goal = [axes['x']['goal'], axes['y']['goal']]
    return {
        'method': planner.method,
        'straight': bool(planner.straight),
        'command_length': float(planner.command_length),
        'move_time': move.duration,
        'start': start,
        'goal': goal,
        'distance': math.hypot(goal[0] - start[0], goal[1] - start[1]),
        'line_deviation': dev.value,
        'line_deviation_bound': dev.bound,
        'sample_rate': cfg.x.sample_rate,
        **axes,
    }


@dataclass(frozen=True)
class DesignSwing:
    """The response of the design modes to a two-axis move: no pendulum, only its modes.

    Each mode i is written as its equivalent simple pendulum, of length g / omega_i^2:
    ``q'' + 2 zeta omega q' + omega^2 q = -u''`` per plane, q [m] the bob's offset from the
    trolley (a simple pendulum's x_load - x_trolley, to first order).

    Attributes
    ----------
    t : numpy.ndarray
        (K,) times [s] at the sample rate, through the window after the stop.
    trolley : numpy.ndarray
        (K, 2) trolley position (x, y) [m].
    offset_x, offset_y : numpy.ndarray
        (K, M) q of every design mode in the x and in the y plane [m].
    load : numpy.ndarray
        (K, 2) the lowest mode's equivalent bob: trolley plus its offsets [m].

    """

    t: np.ndarray
    trolley: np.ndarray
    offset_x: np.ndarray
    offset_y: np.ndarray
    load: np.ndarray


def design_swing(move, cfg, window: float | None = None) -> DesignSwing:
    """Return the design modes' response to ``move``, held at each axis's sample rate.

    ``window`` [s] after the stop defaults to :data:`DESIGN_WINDOW_PERIODS` periods of the
    lowest mode of either axis. The response is exact for setpoints held for a sample
    period (:func:`.residual.modal_response`).
    """
    lowest = min(float(c.modes.omega[0]) for c in cfg.axes)
    if window is None:
        window = DESIGN_WINDOW_PERIODS * 2.0 * math.pi / lowest
    rate = cfg.x.sample_rate
    t = sample_times(move.duration + window, rate)
    p, _, a = move.sample(t)
    offsets = [modal_response(-a[:, i], 1.0 / rate, c.modes) for i, c in enumerate(cfg.axes)]
    load = p + np.column_stack([q[:, 0] for q in offsets])
    return DesignSwing(t, p, offsets[0], offsets[1], load)


@dataclass(frozen=True)
class XYRun:
    """One two-axis move of a pendulum: simulated offline in both planes, or recorded.

    Attributes
    ----------
    method : str
        The planner's method.
    straight : bool
        True for a straight-line (PIC/WIC, same modes) design.
    move_time : float
        Duration of the move [s].
    t : numpy.ndarray
        (K,) times from the start of the move [s].
    trolley, load : numpy.ndarray
        (K, 2) trolley (on the planned move: the ideal drive) and lowest mass horizontal
        positions (x, y) [m].
    phi, psi : numpy.ndarray
        (K, N) cable angles in the x and in the y plane [rad], top to bottom.
    trolley_deviation : Deviation
        The trolley path's largest distance from the line: offline of the planned move
        (:func:`line_deviation`, to its bound), recorded over the samples (bound nan: the
        record is all there is).
    load_deviation : float
        The load's largest distance from the line over the samples [m], stop and window
        included.
    swing : tuple of float
        The largest |angle| of any cable over the window after the stop, x plane, y plane
        [rad].
    window : float
        Length of that window [s].
    left_out : float
        Stall time that the closed loop's shared clock left out [s] (0 offline).
    input : str
        What the plant followed in closed loop: ``setpoint`` or ``trajectory`` (offline:
        the exact move sampled at the record's rate, ``setpoint``).

    """

    method: str
    straight: bool
    move_time: float
    t: np.ndarray
    trolley: np.ndarray
    load: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    trolley_deviation: Deviation
    load_deviation: float
    swing: tuple
    window: float
    left_out: float = 0.0
    input: str = 'setpoint'


def measure_xy(planner, move_time: float, t, trolley, load, phi, psi, start, goal,
               window: float, trolley_deviation: Deviation | None = None,
               **record) -> XYRun:
    """Return the :class:`XYRun` of a two-axis record, its figures measured from it.

    Parameters
    ----------
    planner : XYPlanner or PerAxisPlanner
        What planned the move (its method and whether its moves are straight).
    move_time : float
        Duration of the planned move [s]: the swing is measured after it.
    t, trolley, load, phi, psi : array_like
        The record from the start of the move (see :class:`XYRun`).
    start, goal : array_like
        (x, y) [m]: the straight line.
    window : float
        Length of the swing's window after the stop [s].
    trolley_deviation : Deviation, optional
        The trolley's, when known better than from the samples (the planned move's).
    **record
        ``left_out``, ``input`` (see :class:`XYRun`).

    """
    if trolley_deviation is None:
        d = across_line(trolley, start, goal)
        k = int(np.argmax(d))
        trolley_deviation = Deviation(float(d[k]), float(t[k]), math.nan)
    return XYRun(planner.method, bool(planner.straight), move_time, np.asarray(t),
                 np.asarray(trolley), np.asarray(load), np.asarray(phi), np.asarray(psi),
                 trolley_deviation, float(np.max(across_line(load, start, goal))),
                 swing_after_xy(t, phi, psi, move_time, window), window, **record)


def simulate_xy_run(pendulum: Pendulum, planner, start, goal, window: float,
                    rate: float = 1000.0) -> XYRun:
    """Simulate one two-axis move of ``pendulum``, from rest at ``start`` to ``goal``.

    Parameters
    ----------
    pendulum : Pendulum
        The load, the same in both planes (two planar pendulums, as
        :func:`.plant.xy.simulate_xy`: exact to first order, each plane's own nonlinear
        terms kept).
    planner : XYPlanner or PerAxisPlanner
        Plans the move.
    start, goal : array_like
        (x, y) [m].
    window : float
        Time simulated after the stop, over which the swing is measured [s].
    rate : float
        Sample rate of the trolley acceleration and of the record [Hz] (linear between
        samples in the integrator).

    """
    move = planner.plan(start, goal)
    t = sample_times(move.duration + window, rate)
    p, v, a = move.sample(t)
    # Each plane under the ideal drive, as plant_node runs it: the trolley put on the
    # sampled position and velocity at every sample, so a step of the acceleration
    # between samples (TORB's) leaves no drift of the trolley (the acceleration alone,
    # linear between samples, left TORB's trolley drifting 0.75 mm/s after its stop).
    plant = Plant(pendulum)
    states = [plant.simulate(t, p[:, i], v[:, i], a[:, i]) for i in range(2)]
    phi, psi = (split_state(pendulum, s)[2] for s in states)
    return measure_xy(planner, move.duration, t, p, load_position(pendulum, *states), phi,
                      psi, start, goal, window, line_deviation(move))
