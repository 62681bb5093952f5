"""Know the modes: a test move, its modes identified, designs at them, and the comparison.

The workflow of a crane whose modes are not the pendulum formula's (a servo drive shifts
and damps the swing, see :mod:`~shaped_cmd_ros.plant.drive`):

1. a small TORB test move at the configuration's limits, its response recorded;
2. :func:`~shaped_cmd_ros.identify.identify` on that record (the confident modes);
3. designs at the identified modes, beside those tuned to the configuration's
   ``natural_frequencies`` (the formula), see :func:`candidates`;
4. one move per design on the same plant, and the swing left after the stop.

Every move goes through a ``runner(shaper, planner, goal, window) -> Run``: the real
nodes in closed loop (:func:`~shaped_cmd_ros.harness.run_move`, the demo's), or the plant
model offline (:func:`~shaped_cmd_ros.runs.simulate_run`, deterministic), so both run the
same steps. This module is ROS-free.

Two swings are measured after each move. ``swing`` is max |theta_i| from the planned stop
over the drive's settling time plus the window: what the crane shows. ``residual`` is the
same from the end of the settling time on: the vibration that the design left, without
the quasi-static lean of a soft drive's trolley that still catches up with the stopped
setpoint (``a / g`` while it decelerates, gone after a few time constants of the drive).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .config import ShaperConfig
from .identify import Identification, IdentifyError, Record, identify
from .planners import make_planner
from .plant.drive import Plant
from .runs import Run, swing_after

#: Test move [m]: small, so the swing stays in the linear range (under a degree on the
#: 12 m crane of config/servo_pendulum.yaml), at the configuration's limits.
TEST_MOVE = 0.2
#: Free response recorded after the test move [s]: about three periods of the crane's
#: swing, enough for 0.2 % (test_identify_servo.py).
FREE_RESPONSE = 20.0
#: Default band of the robust design at the identified modes (+-5 %), unless the
#: identification suggests a wider one.
BAND = 0.05
#: The drive's transient after the stop is over when its slowest real pole has decayed
#: to 1 %: log(100) time constants.
SETTLE_DECAYS = math.log(100.0)
#: Swing window after the settling time, in periods of the slowest design mode: every
#: mode shows its amplitude.
WINDOW_PERIODS = 1.5

Runner = Callable[[ShaperConfig, object, float, float], Run]


@dataclass(frozen=True)
class Candidate:
    """One design of the comparison.

    Attributes
    ----------
    key : str
        Short name: ``pic_formula``, ``pic_identified``, ``pic_robust``, ``zv_formula``,
        ``zvd_formula``.
    label : str
        For tables and figures.
    cfg : ShaperConfig
        The validated shaper parameters of the design.

    """

    key: str
    label: str
    cfg: ShaperConfig


@dataclass(frozen=True, eq=False)
class Result:
    """One design's move and the swings after it.

    Attributes
    ----------
    candidate : Candidate
        The design.
    run : Run
        The move, recorded until the settling time plus the window after the stop.
    residual : float
        Max |theta_i| over the window after the settling time [rad].
    command_length : float
        The planner's tau [s] (see :attr:`Planner.command_length`).

    """

    candidate: Candidate
    run: Run
    residual: float
    command_length: float


@dataclass(frozen=True, eq=False)
class Workflow:
    """Everything the workflow measured.

    Attributes
    ----------
    test : Run
        The test move and its free response.
    identification : Identification
        The modes identified from it.
    settle : float
        The drive's settling time after a stop [s] (0 for the ideal drive).
    window : float
        Swing window after the settling time [s].
    results : tuple of Result
        One per design, in the order of :func:`candidates`.

    """

    test: Run
    identification: Identification
    settle: float
    window: float
    results: tuple


def settle_time(plant: Plant) -> float:
    """Return the time [s] for the drive's slowest real pole to decay to 1 %.

    The real poles of the closed loop are the trolley catching up with its setpoint; the
    ideal drive has none (0 s).
    """
    modes = plant.modes()
    rates = modes.omega[~modes.oscillatory]
    return float(SETTLE_DECAYS / np.min(rates)) if rates.size else 0.0


def identified_config(cfg: ShaperConfig, identification: Identification) -> ShaperConfig:
    """Return ``cfg`` with the confident identified modes as its design modes.

    A damping ratio fitted slightly below zero (within its uncertainty) is taken as 0.

    Raises
    ------
    IdentifyError
        If no mode was identified with confidence.

    """
    modes = identification.confident
    if not modes:
        raise IdentifyError('the test move left no mode identified with confidence: '
                            'nothing to design at')
    return _with(cfg, natural_frequencies=[m.omega for m in modes],
                 damping_ratios=[max(m.zeta, 0.0) for m in modes])


def candidates(cfg: ShaperConfig, identification: Identification,
               band: float = BAND) -> tuple[Candidate, ...]:
    """Return the designs of the comparison.

    PIC at the configuration's modes (the formula) and at the identified ones; a robust
    PIC at the identified modes over the band ``max(band, suggested)``, where
    ``suggested`` is the identification's frequency tolerance (its uncertainty, 3
    sigma), and its damping tolerance likewise; ZV and ZVD at the configuration's modes.
    Each takes the configuration's limits and options that apply to its method.

    Parameters
    ----------
    cfg : ShaperConfig
        The configuration (any method; its ``natural_frequencies`` are the formula's).
    identification : Identification
        The identified modes.
    band : float
        Relative frequency band of the robust design [-], in (0, 0.9].

    """
    if not 0.0 < band <= 0.9:
        raise ValueError(f'band: expected a relative band in (0, 0.9], got {band!r}')
    identified = identified_config(cfg, identification)
    tolerance = max(band, identification.frequency_tolerance)
    # The band design chooses its own length and is not combined with minimum_time; it
    # covers identify's damping uncertainty as well.
    robust = _with(identified.for_method('pic'), frequency_tolerance=tolerance,
                   damping_tolerance=identification.damping_tolerance,
                   command_length=0.0, minimum_time=False)
    return (
        Candidate('pic_formula', 'pic, formula', cfg.for_method('pic')),
        Candidate('pic_identified', 'pic, identified', identified.for_method('pic')),
        Candidate('pic_robust', f'pic +-{100 * tolerance:.3g} %, identified', robust),
        Candidate('zv_formula', 'zv, formula', cfg.for_method('zv')),
        Candidate('zvd_formula', 'zvd, formula', cfg.for_method('zvd')),
    )


def _with(cfg: ShaperConfig, **values) -> ShaperConfig:
    merged = dataclasses.asdict(cfg)
    merged.update(values)
    return ShaperConfig.from_values(merged, start_within_limits=False, any_method=True)


def run_workflow(cfg: ShaperConfig, runner: Runner, settle: float, goal: float | None = None,
                 test_move: float = TEST_MOVE, free: float = FREE_RESPONSE,
                 window: float = 0.0, band: float = BAND, keys=None,
                 progress: Callable[[str], None] | None = None) -> Workflow:
    """Run the workflow of the module docstring.

    Parameters
    ----------
    cfg : ShaperConfig
        The shaper's configuration (limits, formula modes, start position).
    runner : callable
        ``runner(shaper, planner, goal, window) -> Run``: one move from the shaper's
        ``initial_position`` to ``goal``, recorded for ``window`` seconds after it.
    settle : float
        The drive's settling time after a stop [s] (:func:`settle_time`).
    goal : float, optional
        Target of the compared moves [m]; default 1 m from ``initial_position``.
    test_move : float
        Length of the TORB test move [m], not 0.
    free : float
        Free response recorded after the test move [s], > 0.
    window : float
        Shortest swing window after the settling time [s]; it is at least
        :data:`WINDOW_PERIODS` periods of the slowest identified mode.
    band : float
        Band of the robust design (see :func:`candidates`).
    keys : iterable of str, optional
        The :attr:`Candidate.key` of the designs to run; default all.
    progress : callable, optional
        Called with a line of text before each step and with its outcome.

    Returns
    -------
    Workflow
        The record, the modes and one result per design.

    Raises
    ------
    IdentifyError
        If the test move's record shows no mode with confidence.
    DesignError
        If a design cannot meet its limits.

    """
    say = progress or (lambda _: None)
    start = cfg.initial_position
    goal = start + 1.0 if goal is None else goal
    torb = cfg.for_method('torb')
    say(f'test move: torb {start:g} m -> {start + test_move:g} m, then {free:g} s of free '
        'response')
    test = runner(torb, make_planner(torb), start + test_move, free)
    identification = identify(Record(test.t, test.position, test.theta))
    chosen = [c for c in candidates(cfg, identification, band)
              if keys is None or c.key in keys]
    slowest = min(m.omega for m in identification.confident)
    window = max(window, WINDOW_PERIODS * 2.0 * math.pi / slowest)
    results = []
    for c in chosen:
        say(f'{c.label}: {start:g} m -> {goal:g} m')
        planner = make_planner(c.cfg)
        run = runner(c.cfg, planner, goal, settle + window)
        residual = swing_after(run.t, run.theta, run.move_time + settle, window)
        results.append(Result(c, run, residual, planner.command_length))
        say(f'  move time {run.move_time:.3f} s, swing {np.degrees(run.swing):.4f} deg, '
            f'residual {np.degrees(residual):.4f} deg')
    return Workflow(test, identification, settle, window, tuple(results))


def modes_text(workflow: Workflow, cfg: ShaperConfig, plant: Plant | None = None) -> str:
    """Return the identified modes beside the formula's (and the plant's, if given)."""
    ident = workflow.identification
    lines = [f"{'':<26}{'omega [rad/s]':>14}{'zeta':>9}"]
    for w, z in zip(cfg.modes.omega, cfg.modes.zeta, strict=True):
        lines.append(f"{'formula (configuration)':<26}{w:14.5f}{z:9.4f}")
    for m in ident.modes:
        flag = '  uncertain: not used' if m.uncertain else ''
        lines.append(f"{'identified':<26}{m.omega:14.5f}{m.zeta:9.4f}  +- "
                     f'{m.omega_sigma:.2g} rad/s, {m.zeta_sigma:.2g}{flag}')
    if plant is not None:
        modes = plant.modes()
        for w, z in zip(modes.omega[modes.oscillatory], modes.zeta[modes.oscillatory],
                        strict=True):
            lines.append(f"{'plant, linear closed loop':<26}{w:14.5f}{z:9.4f}  (reference)")
    lines.append(f'identification window {ident.window[0]:.3f} .. {ident.window[1]:.3f} s of '
                 f'the test record; suggested frequency_tolerance '
                 f'{ident.frequency_tolerance:.3g}')
    return '\n'.join(lines)


def table(workflow: Workflow) -> str:
    """Return the comparison: command length, move time, swing and residual per design."""
    lines = [f"{'design':<28}{'tau':>8}{'move time':>11}{'swing':>10}{'residual':>10}",
             f"{'':<28}{'[s]':>8}{'[s]':>11}{'[deg]':>10}{'[deg]':>10}"]
    for r in workflow.results:
        lines.append(f'{r.candidate.label:<28}{r.command_length:8.3f}{r.run.move_time:11.3f}'
                     f'{np.degrees(r.run.swing):10.4f}{np.degrees(r.residual):10.4f}')
    lines.append(f'swing: max |theta| from the stop over {workflow.settle:.3g} s (the drive '
                 f'settling) + {workflow.window:.3g} s; residual: over the last '
                 f'{workflow.window:.3g} s only')
    return '\n'.join(lines)
