"""Identification methods compared on the same records: time per record and accuracy.

Records: the quintuple rig (config/quintuple_pendulum.yaml, joint damping 1e-4 N m s/rad)
after a small TORB move (5 cm, 0.5 m/s^2, 0.03 m/s), 0.01 deg sensor noise and 0.001 deg
quantisation, several noise seeds, analysed over 10 s and over the first 4 s of the free
response. Truth: pendulum.linear_modes of the same plant. Methods:

* ``peaks``: the strongest peaks of the periodogram (Hann window, zero-padded 16 times),
  damping from the half-power width: the resolution-limited spectral baseline.
* ``era``: the ERA model alone (python-control's eigensys_realization, via
  identify.era_modes), the N strongest modes.
* ``era+fit``: identify with --modes 5: ERA start, then the shared-pole fit.
* ``auto``: identify as the executable runs by default (order chosen by BIC).

Each line gives the worst relative frequency error and the worst absolute damping error
of the modes found (the nearest within 2 % of a true mode), the number of true modes
missed over all seeds' worst case, and the time per record, also as ratios to
``era+fit``; against linear_modes and against the eigenvalues of the damped linear
model (which linear_modes approximates to 1.4e-4 here). Run: ``python bench/bench_identify.py``.
"""

import time

import numpy as np
import scipy.signal

from shaped_cmd_ros.identify import Record, era_modes, identify, prepare
from shaped_cmd_ros.planners.torb import TorbPlanner
from shaped_cmd_ros.plant.pendulum import (
    Pendulum,
    linear_modes,
    linearize,
    simulate,
    split_state,
)

PLANT = Pendulum((0.21, 0.11, 0.21, 0.11, 0.11), (0.15, 0.15, 0.10, 0.10, 0.10),
                 joint_damping=(1e-4,))
MODES = 5
SEEDS = (0, 1, 2)
WINDOWS = (10.0, 4.0)


def records():
    move = TorbPlanner('torb', 0.03, 0.5).plan(0.0, 0.05)
    t = np.arange(0.0, move.duration + max(WINDOWS), 1e-3)
    position, _, acceleration = move.sample(t)
    _, _, theta, _ = split_state(PLANT, simulate(PLANT, t, acceleration))
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        quantum = np.radians(0.001)
        noisy = np.round((theta + rng.normal(0.0, np.radians(0.01), theta.shape))
                         / quantum) * quantum
        for length in WINDOWS:
            end = min(move.duration + length, t[-1])
            yield length, Record(t, position, noisy), (move.duration, end)


def peaks(record, window):
    signal = prepare(record, window)
    dt = signal.t[1] - signal.t[0]
    f, power = scipy.signal.periodogram(signal.y - signal.y.mean(axis=0), fs=1.0 / dt,
                                        window='hann', nfft=16 * signal.t.size, axis=0)
    power = power.sum(axis=1)
    omega = 2 * np.pi * f
    found, _ = scipy.signal.find_peaks(power)
    found = found[np.argsort(power[found])[::-1][:MODES]]
    widths = scipy.signal.peak_widths(power, found, rel_height=0.5)[0] * (omega[1] - omega[0])
    # Half-power width of a lightly damped mode: 2 zeta omega.
    return omega[found], widths / (2 * omega[found])


def era(record, window):
    signal = prepare(record, window)
    omega, zeta = era_modes(signal.t - signal.t[0], signal.y, 2 * MODES + 6, signal.top)
    return omega[:MODES], zeta[:MODES]


def era_fit(record, window):
    result = identify(record, modes=MODES, window=window)
    return np.array([m.omega for m in result.modes]), np.array([m.zeta for m in result.modes])


def auto(record, window):
    result = identify(record, window=window)
    return (np.array([m.omega for m in result.confident]),
            np.array([m.zeta for m in result.confident]))


def damped_modes(plant):
    """Return (omega, zeta) of the eigenvalues of the damped linear model, ascending.

    linear_modes neglects the coupling of the modes by the joint damping; these do not,
    so the errors against them are those of the identification alone.
    """
    m0, k0, c0, _ = linearize(plant)
    n = plant.n
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(m0, k0), -np.linalg.solve(m0, c0)]])
    s = np.linalg.eigvals(a)
    s = s[s.imag > 0]
    s = s[np.argsort(np.abs(s))]
    return np.abs(s), -s.real / np.abs(s)


def errors(omega, zeta, truth):
    """Return the worst frequency (relative) and damping errors, and the modes missed.

    A true mode counts as found by the nearest estimate within 2 % of it.
    """
    worst_w, worst_z, missed = 0.0, 0.0, 0
    for w, z in zip(*truth, strict=True):
        k = int(np.argmin(np.abs(omega - w))) if omega.size else None
        if k is None or abs(omega[k] / w - 1.0) > 0.02:
            missed += 1
            continue
        worst_w = max(worst_w, abs(omega[k] / w - 1.0))
        worst_z = max(worst_z, abs(zeta[k] - z))
    return worst_w, worst_z, missed


def main():
    truths = {'linear_modes': (linear_modes(PLANT).omega, linear_modes(PLANT).zeta),
              'damped eigenvalues': damped_modes(PLANT)}
    methods = {'peaks': peaks, 'era': era, 'era+fit': era_fit, 'auto': auto}
    data = list(records())
    identify(data[0][1], window=data[0][2])  # imports and first-call costs out of the times
    for length in WINDOWS:
        rows = {}
        for name, method in methods.items():
            times, results = [], []
            for window_length, record, window in data:
                if window_length == length:
                    began = time.perf_counter()
                    results.append(method(record, window))
                    times.append(time.perf_counter() - began)
            rows[name] = (np.median(times), results)
        print(f'{length:g} s of free response, {len(SEEDS)} noise seeds, worst case over '
              f'seeds and modes; time per record, median')
        for truth_name, truth in truths.items():
            table = {name: (seconds, *np.max([errors(w, z, truth) for w, z in results],
                                             axis=0))
                     for name, (seconds, results) in rows.items()}
            reference = table['era+fit']
            print(f'  against {truth_name}:')
            print(f"  {'method':8} {'freq err':>10} {'/era+fit':>9} {'zeta err':>10} "
                  f"{'/era+fit':>9} {'missed':>7} {'time [s]':>9} {'/era+fit':>9}")
            for name, (seconds, w, z, missed) in table.items():
                print(f'  {name:8} {w:10.2e} {w / reference[1]:9.3g} {z:10.2e} '
                      f'{z / reference[2]:9.3g} {int(missed):7d} {seconds:9.3f} '
                      f'{seconds / reference[0]:9.3g}')


if __name__ == '__main__':
    main()
