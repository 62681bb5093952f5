"""Every figure of the tools: profiles, sensitivity curves, closed-loop runs (PNG, no screen).

One matplotlib set-up (:func:`_figure`: the Agg back end, files only) and every figure
closed once written (:func:`_save`), so a tool or a test that draws many leaks none.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .analysis import accelerate_part, sample_times, sweep


def _figure(rows: int, cols: int = 1, **kwargs):
    import matplotlib
    matplotlib.use('Agg')  # files only: works without a display
    import matplotlib.pyplot as plt
    kwargs.setdefault('figsize', (8 * cols, 2.4 * rows))
    return plt.subplots(rows, cols, constrained_layout=True, squeeze=False, **kwargs)


def _save(fig, path: str, dpi: int = 120) -> None:
    import matplotlib.pyplot as plt
    try:
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)


def _profiles(axes, move, rate, label):
    t = sample_times(move.duration, rate)
    p, v, a = move.sample(t)
    for ax, y in zip(axes, (a, v, p), strict=True):
        ax.plot(t, y, label=label)


def _label(axes):
    for ax, name in zip(axes, ('acceleration [m/s^2]', 'velocity [m/s]', 'position [m]'),
                        strict=True):
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[2].set_xlabel('t [s]')


def _sensitivity(ax, ratios, curves: dict):
    for name, c in curves.items():
        ax.semilogy(ratios, np.maximum(100.0 * c, 1e-6), label=name)
    ax.axhline(5.0, color='k', lw=0.8, ls='--')
    ax.set_xlabel('true / design frequency (all modes)')
    ax.set_ylabel('residual [% of unshaped]')
    ax.set_ylim(1e-3, 300)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8, ncol=4)


def plot_move(path: str, planner, move, cfg) -> None:
    """Draw the move's profiles and the sensitivity of its accelerate part to ``path``."""
    fig, axes = _figure(4)
    axes = axes[:, 0]
    _profiles(axes[:3], move, cfg.sample_rate, planner.method)
    _label(axes[:3])
    ratios = np.linspace(0.5, 1.5, 401)
    curve = sweep(accelerate_part(planner), cfg.modes.scaled, ratios)
    _sensitivity(axes[3], ratios, {planner.method: curve})
    fig.suptitle(f'{planner.method}: tau = {planner.command_length:.4f} s, '
                 f'move time {move.duration:.4f} s')
    _save(fig, path)


def plot_comparison(path: str, rate: float, rows: list[dict], moves: dict) -> None:
    """Draw every method's profiles and sensitivity curve.

    Parameters
    ----------
    path : str
        PNG file.
    rate : float
        Sample rate of the profiles [Hz].
    rows : list of dict
        Rows of :func:`~shaped_cmd_ros.analysis.compare` (their ``curve``).
    moves : dict
        method -> the move that the row describes.

    """
    fig, axes = _figure(4)
    axes = axes[:, 0]
    curves = {}
    for r in rows:
        if 'error' in r:
            continue
        _profiles(axes[:3], moves[r['method']], rate, r['method'])
        curves[r['method']] = r['curve']
    _label(axes[:3])
    axes[0].legend(fontsize=8, ncol=4)
    _sensitivity(axes[3], np.linspace(0.5, 1.5, len(next(iter(curves.values())))), curves)
    _save(fig, path)


def plot_runs(path: str, runs: list, goal: float) -> None:
    """Draw trolley position and cable angles over time, one row per closed-loop run.

    ``runs`` are :class:`~shaped_cmd_ros.runs.Run`.
    """
    fig, axes = _figure(len(runs), 2, figsize=(11, 2.2 * len(runs) + 0.6), sharex=True)
    for (left, right), r in zip(axes, runs, strict=True):
        left.plot(r.t, r.position, color='k')
        left.axhline(goal, color='0.6', lw=0.8, ls=':')
        label = r.method if r.input == 'setpoint' else f'{r.method} ({r.input})'
        left.set_ylabel(f'{label}\ntrolley [m]')
        for i in range(r.theta.shape[1]):
            right.plot(r.t, np.degrees(r.theta[:, i]), lw=0.9, label=f'theta_{i + 1}')
        right.set_ylabel('angle [deg]')
        right.set_title(f'swing after the stop {np.degrees(r.swing):.3f} deg', fontsize=9)
        for ax in (left, right):
            ax.axvspan(r.move_time, r.move_time + r.window, color='0.9')
            ax.grid(True, alpha=0.3)
    axes[0, 1].legend(fontsize=7, ncol=5, loc='upper right')
    for ax in axes[-1]:
        ax.set_xlabel('time from the start of the move [s] (shaded: swing window)')
    _save(fig, path, dpi=110)


def plot_joystick(path: str, runs: list) -> None:
    """Draw joystick runs: velocity command and trolley velocity, position, swing over time.

    ``runs`` are :class:`~shaped_cmd_ros.joystick.JoystickRun` of one script, the
    reference first. The command is the velocity held (none in a silence); the swing is
    max |theta_i| over every cable, on a log scale (the shaped runs' is 1e-3 of the
    ramp's); dotted lines mark the start of each change of the first run, shaded spans
    the swing windows of the last.
    """
    from .joystick import changes

    fig, axes = _figure(3, figsize=(11, 8), sharex=True)
    axes = axes[:, 0]
    first = runs[0]
    # The command: each request held until the next one, none through a silence.
    steps = [(r.time, np.nan if r.velocity is None else r.velocity) for r in first.script]
    times = [t for t, _ in steps] + [float(first.t[-1])]
    held = [v for _, v in steps] + [steps[-1][1]]
    axes[0].step(times, held, where='post', color='k', lw=1.6, ls='--',
                 label='velocity_command')
    for r in runs:
        axes[0].plot(r.t, r.velocity, lw=1.0, label=f'{r.method}: trolley')
        axes[1].plot(r.t, r.position, lw=1.0, label=r.method)
        swing = np.degrees(np.max(np.abs(r.theta), axis=1))
        axes[2].semilogy(r.t, np.maximum(swing, 1e-5), lw=0.8, label=r.method)
    for bound in first.limits:
        axes[1].axhline(bound, color='tab:red', lw=0.8, ls=':')
    for c in changes(runs[-1]):
        axes[2].axvspan(c.end, c.until, color='0.93')
    for c in changes(first):
        for ax in axes:
            ax.axvline(c.start, color='0.5', lw=0.7, ls=':')
        axes[0].annotate(c.label, (c.start, 1.0), xycoords=('data', 'axes fraction'),
                         fontsize=7, rotation=90, va='top', ha='right')
    axes[0].set_ylabel('velocity [m/s]')
    axes[1].set_ylabel('trolley [m]\n(dotted: position_limits)')
    axes[2].set_ylabel('max |theta_i| [deg]')
    axes[2].set_ylim(1e-4, 180.0)
    axes[2].set_xlabel(f'time from the start of the script [s] (shaded: {runs[-1].method} '
                       'swing windows)')
    for ax in axes:
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=7, loc='upper right')
    _save(fig, path, dpi=110)


def plot_workflow(path: str, workflow) -> None:
    """Draw the identification workflow (:class:`~shaped_cmd_ros.workflow.Workflow`).

    Top: the test move (trolley; angles with the fitted free response dashed, the
    analysis window shaded). Bottom: each design's lowest cable angle from the stop on
    (the drive's settling time dotted), and move time against the swing after the stop
    (filled: the residual after the settling time; open: from the stop).
    """
    fig, axes = _figure(2, 2, figsize=(12, 7))
    test, ident = workflow.test, workflow.identification
    axes[0, 0].plot(test.t, test.position, color='k')
    axes[0, 0].set_ylabel('trolley [m]')
    axes[0, 0].set_title('test move (torb)', fontsize=9)
    for i in range(test.theta.shape[1]):
        line, = axes[0, 1].plot(test.t, np.degrees(test.theta[:, i]), lw=0.8,
                                label=f'theta_{i + 1}')
        axes[0, 1].plot(ident.t, np.degrees(ident.fitted[:, i]), color=line.get_color(),
                        lw=1.2, ls='--')
    modes = ', '.join(f'{m.omega:.5g} rad/s, zeta {m.zeta:.3g}' for m in ident.confident)
    axes[0, 1].set_title(f'identified: {modes} (dashed: fit)', fontsize=9)
    axes[0, 1].set_ylabel('angle [deg]')
    axes[0, 1].legend(fontsize=7, loc='upper right')
    for ax in axes[0]:
        ax.axvspan(*ident.window, color='0.92')
        ax.set_xlabel('time from the start of the test move [s] (shaded: analysis window)')
    for r in workflow.results:
        after = r.run.t >= r.run.move_time
        t = r.run.t[after] - r.run.move_time
        label = r.candidate.label
        axes[1, 0].plot(t, np.degrees(r.run.theta[after, -1]), lw=0.9, label=label)
        axes[1, 1].semilogy(r.run.move_time, np.degrees(r.residual), 'o', label=label)
        axes[1, 1].semilogy(r.run.move_time, np.degrees(r.run.swing), 'o', mfc='none',
                            color=axes[1, 1].lines[-1].get_color())
    axes[1, 0].axvline(workflow.settle, color='k', lw=0.8, ls=':')
    axes[1, 0].set_xlabel('time from the stop [s] (dotted: the drive has settled)')
    axes[1, 0].set_ylabel('lowest cable angle [deg]')
    axes[1, 0].legend(fontsize=7, loc='upper right')
    axes[1, 1].set_xlabel('move time [s]')
    axes[1, 1].set_ylabel('swing after the stop [deg]')
    axes[1, 1].set_title('filled: residual after settling; open: from the stop', fontsize=9)
    axes[1, 1].legend(fontsize=7)
    for ax in axes.ravel():
        ax.grid(True, which='both', alpha=0.3)
    _save(fig, path, dpi=110)


def plot_identification(path: str, record, result) -> None:
    """Draw the record, the fitted response and the spectrum with the modes marked.

    ``record`` is an :class:`~shaped_cmd_ros.identify.Record`, ``result`` its
    :class:`~shaped_cmd_ros.identify.Identification`.
    """
    import matplotlib.pyplot as plt
    import scipy.signal

    fig, axes = _figure(3, figsize=(9, 9))
    axes = axes[:, 0]
    axes[0].plot(record.t, record.trolley, color='k')
    axes[0].set_ylabel('trolley [m]')
    for ax in axes[:2]:
        ax.axvspan(*result.window, color='0.92')
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for c in range(record.channels):
        colour = colours[c % len(colours)]
        axes[1].plot(record.t, np.degrees(record.theta[:, c]), color=colour, lw=0.6,
                     label=f'theta_{c + 1}')
        axes[1].plot(result.t, np.degrees(result.fitted[:, c]), color=colour, lw=1.2,
                     ls='--')
    axes[1].set_ylabel('angle [deg] (dashed: fit)')
    axes[1].set_xlabel('t [s] (shaded: analysis window)')
    axes[1].legend(fontsize=7, ncol=min(record.channels, 6), loc='upper right')
    dt = result.t[1] - result.t[0]
    f, power = scipy.signal.periodogram(result.measured - result.measured.mean(axis=0),
                                        fs=1.0 / dt, window='hann', axis=0)
    axes[2].semilogy(2.0 * np.pi * f[1:], power[1:].sum(axis=1), color='k', lw=0.8)
    for i, m in enumerate(result.modes, 1):
        axes[2].axvline(m.omega, color='tab:red' if not m.uncertain else '0.6', ls=':')
        axes[2].annotate(f'{i}: {m.omega:.4g}', (m.omega, 1.0), xycoords=('data',
                         'axes fraction'), fontsize=7, rotation=90, va='top', ha='right')
    axes[2].set_xlabel('omega [rad/s] (dotted: identified modes, grey: uncertain)')
    axes[2].set_ylabel('power of the window [rad^2/Hz]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    _save(fig, path, dpi=110)


class Trace(NamedTuple):
    """One two-axis move for :func:`plot_top_view`, as plain arrays.

    Attributes
    ----------
    label : str
        Its name in the legend (the method).
    t : numpy.ndarray
        (K,) times from the start of the move [s].
    trolley, load : numpy.ndarray
        (K, 2) horizontal positions (x, y) [m] of the trolley and of the load.
    swing_x, swing_y : numpy.ndarray
        (K, M) swing in the x and in the y plane (cable angles, or modal offsets), in the
        unit that the figure's ``swing_label`` names; one column per cable or mode (the
        planes' counts may differ).
    move_time : float
        When the trolley stops [s].

    """

    label: str
    t: np.ndarray
    trolley: np.ndarray
    load: np.ndarray
    swing_x: np.ndarray
    swing_y: np.ndarray
    move_time: float


def plot_top_view(path: str, traces, start, goal, swing_label: str, load_label: str = 'load',
                  title: str = '') -> None:
    """Draw the top view of two-axis moves, their distance from the line and their swing.

    Left: the x-y paths of trolley (solid) and load (dashed) of every trace, the
    straight line from start to goal (dotted), start and goal marked. Middle: the
    distance of trolley and load from that line against time. Right: the swing of every
    column in the x plane (solid) and the y plane (dashed) against time. The stop of each
    trace dotted.

    Parameters
    ----------
    path : str
        PNG file.
    traces : sequence of Trace
        The moves (the same start and goal).
    start, goal : array_like
        (x, y) [m].
    swing_label : str
        y label of the swing panel, with its unit.
    load_label : str
        What the dashed path is.
    title : str
        Figure title.

    """
    import matplotlib.pyplot as plt

    from .analysis_xy import across_line

    fig, axes = _figure(1, 3, figsize=(16, 5.0))
    top, across, swing = axes[0]
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    top.plot(*np.transpose([start, goal]), color='k', lw=0.8, ls=':', label='straight line')
    top.plot(*start, 'ko', ms=6, label='start')
    top.plot(*goal, 'k*', ms=10, label='goal')
    for i, tr in enumerate(traces):
        colour = colours[i % len(colours)]
        top.plot(tr.trolley[:, 0], tr.trolley[:, 1], color=colour, lw=1.2,
                 label=f'{tr.label}: trolley')
        top.plot(tr.load[:, 0], tr.load[:, 1], color=colour, lw=0.9, ls='--',
                 label=f'{tr.label}: {load_label}')
        across.plot(tr.t, across_line(tr.trolley, start, goal), color=colour, lw=1.2,
                    label=f'{tr.label}: trolley')
        across.plot(tr.t, across_line(tr.load, start, goal), color=colour, lw=0.9, ls='--',
                    label=f'{tr.label}: {load_label}')
        # The planes may have different numbers of columns (their own modes).
        for plane, values, style in (('x', tr.swing_x, '-'), ('y', tr.swing_y, '--')):
            for column, value in enumerate(np.asarray(values).T):
                swing.plot(tr.t, value, color=colour, lw=0.9, ls=style,
                           alpha=1.0 if column == 0 else 0.5,
                           label=f'{tr.label}: {plane} plane' if column == 0 else None)
        for ax in (across, swing):
            ax.axvline(tr.move_time, color=colour, lw=0.8, ls=':')
    top.set_aspect('equal', adjustable='datalim')
    top.set_xlabel('x [m]')
    top.set_ylabel('y [m]')
    top.set_title('top view', fontsize=9)
    across.set_ylabel('distance from the straight line [m]')
    across.set_title('off the line (solid: trolley, dashed: load)', fontsize=9)
    swing.set_ylabel(swing_label)
    swing.set_title('swing (solid: x plane, dashed: y plane; lighter: further columns)',
                    fontsize=9)
    for ax in (across, swing):
        ax.set_xlabel('t [s] (dotted: the stop)')
    for ax in (top, across, swing):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2 if ax is not across else 1)
    if title:
        fig.suptitle(title, fontsize=10)
    _save(fig, path)
