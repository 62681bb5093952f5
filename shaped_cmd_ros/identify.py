"""Identification of vibration modes from a recorded free response (ROS-free).

A record is what ``plant_node`` publishes on ``joint_states``: time, trolley position and
the cable angles theta_1..theta_N, from any source. After the move the pendulum swings
freely, and every angle is a sum of the same damped sinusoids (one per mode, with an
amplitude and phase per channel)::

    theta_c(t) = sum_k exp(-zeta_k omega_k t) (a_ck cos(w_k t) + b_ck sin(w_k t))
                 + o_c + s_c t,          w_k = omega_k sqrt(1 - zeta_k^2),

plus a per-channel offset and slope, which absorb sensor bias and the quasi-static lean
of a trolley that still creeps slowly towards its goal.

The method, and why:

1. The analysis window starts where the trolley's acceleration has died away
   (:func:`free_response_start`), so the model above holds in it.
2. The angles are low-pass filtered and decimated to about ten samples per period of
   the fastest mode seen in the spectrum: the poles of the slow modes then sit well
   away from z = 1, which conditions the next step, and no information is lost (what is
   left out above the new Nyquist frequency is noise).
3. The eigensystem realization algorithm (python-control's
   ``eigensys_realization``), on all channels at once, gives starting poles. Unlike a
   spectral peak it is not limited to a resolution of 1 / T, so closely spaced modes
   separate from a few seconds of data.
4. A nonlinear least-squares fit of the model, by variable projection (the amplitudes
   are solved linearly for every trial of the poles, so only 2 numbers per mode are
   searched), with the same poles in every channel, refines them: ERA alone is biased
   by noise, the fit is the maximum-likelihood estimate for white noise.
5. With no number of modes given, modes are dropped, weakest first, while that lowers
   the Bayesian information criterion of the fit.
6. Each mode's uncertainty combines the standard error from the fit's Jacobian with
   the systematic disagreement of separate fits to the two halves of the window, which
   sees what the Jacobian cannot (a frequency that drifts with the amplitude, forcing
   that has not died away).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.linalg
import scipy.optimize
import scipy.signal

#: Fewest samples in the analysis window, and fewest after decimation: ERA needs a Hankel
#: matrix of several block rows and columns, the fit more samples than unknowns.
MIN_SAMPLES = 64
#: Samples per period of the fastest mode kept by the decimation (2 is Nyquist); ten keep
#: the fastest pole at 36 degrees on the unit circle and the slow ones clear of z = 1.
SAMPLES_PER_PERIOD = 10.0
#: Fewest samples that the decimation leaves: a slow mode alone does not need ten
#: samples per period, but ERA and the split fits need a few hundred samples.
DECIMATED_SAMPLES = 256
#: Trolley acceleration that still counts as forcing, as a fraction of g times the largest
#: swing: a trolley accelerating at a leans the pendulum quasi-statically by a / g, so
#: this bounds that bias of the free-response model relative to the swing, whatever the
#: move's peak acceleration was (a servo's peak at TORB's corners is five times the
#: setpoint's, and 5 % of it would leave a lean of half the swing in the window). A
#: creeping trolley (soft drive) or a record that holds only the free response is
#: judged by the same physical bound.
FORCING_FRACTION = 0.05
#: Smoothing span of the trolley's acceleration [s].
ACCELERATION_SPAN = 0.05
#: A mode is flagged uncertain when its relative frequency uncertainty exceeds this, or
#: its damping-ratio uncertainty exceeds ZETA_LIMIT: it is then too weak in the record,
#: or too far from the model, to be trusted.
OMEGA_LIMIT = 0.002
ZETA_LIMIT = 0.005
#: Damping ratios of the ERA poles taken as candidate modes: a little below zero (noise
#: can push a very lightly damped pole out of the unit circle) up to well damped.
ERA_ZETA = (-0.2, 0.5)
#: Rows of ERA's Hankel matrix (block rows times channels), at least.
HANKEL_ROWS = 500
#: Share of the response below which the automatic order selection leaves out a mode
#: that is flagged uncertain.
NEGLIGIBLE_SHARE = 1e-3
#: Most modes that the automatic order selection starts from.
MAX_MODES = 12
#: Coverage factor of the suggested tolerances: k standard uncertainties.
COVERAGE = 3.0
GRAVITY = 9.81


class IdentifyError(ValueError):
    """A record that cannot be analysed; ``str()`` is one line with the reason."""


@dataclass(frozen=True, eq=False)
class Record:
    """A recorded response: time, trolley position and cable angles.

    Parameters
    ----------
    t : numpy.ndarray
        (K,) sample times [s], finite and strictly increasing.
    trolley : numpy.ndarray
        (K,) trolley position [m].
    theta : numpy.ndarray
        (K, N) cable angles [rad], top to bottom.

    Raises
    ------
    IdentifyError
        For NaN or infinite values, non-monotonic time, mismatched shapes or too few
        samples.

    """

    t: np.ndarray
    trolley: np.ndarray
    theta: np.ndarray

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        trolley = np.asarray(self.trolley, dtype=float)
        theta = np.asarray(self.theta, dtype=float)
        if theta.ndim == 1:
            theta = theta[:, None]
        if t.ndim != 1 or trolley.shape != t.shape or theta.ndim != 2 or \
                theta.shape[0] != t.size or theta.shape[1] == 0:
            raise IdentifyError(f'record: expected t (K,), trolley (K,) and theta (K, N), got '
                                f'shapes {t.shape}, {trolley.shape}, {theta.shape}')
        if t.size < MIN_SAMPLES:
            raise IdentifyError(f'record too short: {t.size} samples, need at least '
                                f'{MIN_SAMPLES}')
        for name, values in (('t', t), ('trolley', trolley), ('theta', theta)):
            bad = ~np.isfinite(values)
            if np.any(bad):
                row = int(np.argwhere(bad)[0][0])
                raise IdentifyError(f'record: {name} is NaN or infinite at sample {row} '
                                    f'(t = {t[row]:g} s)' if name != 't' else
                                    f'record: t is NaN or infinite at sample {row}')
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            row = int(np.argmax(steps <= 0.0)) + 1
            raise IdentifyError(f'record: time must increase strictly, but t[{row}] = '
                                f'{t[row]:g} s follows {t[row - 1]:g} s')
        for name, value in (('t', t), ('trolley', trolley), ('theta', theta)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def channels(self) -> int:
        """Return the number N of angles."""
        return self.theta.shape[1]


def read_csv(source) -> Record:
    """Read a record from CSV text with the header ``t,trolley,theta_1,...,theta_N``.

    Parameters
    ----------
    source : str or file-like
        A file name, or an open text stream.

    Returns
    -------
    Record
        The record; extra whitespace around names and values is allowed.

    Raises
    ------
    IdentifyError
        For a missing file, a wrong header, a short row or a value that is not a number.

    """
    if isinstance(source, str):
        try:
            with open(source, encoding='utf-8', newline='') as f:
                text = f.read()
        except OSError as exc:
            raise IdentifyError(f'cannot read {source}: {exc.strerror}') from None
    else:
        text = source.read()
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise IdentifyError('record: empty CSV, expected the header t,trolley,theta_1,...')
    header = [cell.strip() for cell in rows[0]]
    n = len(header) - 2
    expected = ['t', 'trolley'] + [f'theta_{i}' for i in range(1, n + 1)]
    if n < 1 or header != expected:
        raise IdentifyError(f"record: expected the header t,trolley,theta_1,...,theta_N, got "
                            f"{','.join(header)!r}")
    data = np.empty((len(rows) - 1, len(header)))
    for k, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise IdentifyError(f'record: line {k + 2} has {len(row)} values, the header '
                                f'{len(header)}')
        try:
            data[k] = [float(cell) for cell in row]
        except ValueError:
            raise IdentifyError(f'record: line {k + 2} holds a value that is not a number: '
                                f'{",".join(row)!r}') from None
    return Record(data[:, 0], data[:, 1], data[:, 2:])


@dataclass(frozen=True)
class IdentifiedMode:
    """One identified mode.

    Attributes
    ----------
    omega : float
        Natural frequency [rad/s].
    zeta : float
        Damping ratio [-] (may come out slightly negative within its uncertainty).
    share : float
        Fraction of the fitted vibration (sum of squares over the window and every
        channel) that this mode carries [-].
    omega_sigma, zeta_sigma : float
        Standard uncertainties of omega [rad/s] and zeta [-].
    amplitudes : tuple of float
        Amplitude per channel at the start of the window [rad].
    uncertain : bool
        True when the uncertainties exceed :data:`OMEGA_LIMIT` (relative) or
        :data:`ZETA_LIMIT`, or the fit left the physical damping range: a mode that is
        barely excited or not in the data.

    """

    omega: float
    zeta: float
    share: float
    omega_sigma: float
    zeta_sigma: float
    amplitudes: tuple
    uncertain: bool


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    modes : tuple of IdentifiedMode
        Ascending in frequency.
    window : tuple of float
        (start, end) of the analysed part of the record [s].
    sample_rate : float
        Rate of the decimated signal that was fitted [Hz].
    residual_rms : float
        RMS of the fit residual over every channel [rad].
    frequency_tolerance : float
        Suggested relative band for the shaper: :data:`COVERAGE` times the largest
        relative frequency uncertainty of the confident modes [-].
    damping_tolerance : float
        Suggested absolute band: :data:`COVERAGE` times the largest damping-ratio
        uncertainty of the confident modes [-].
    t : numpy.ndarray
        (L,) times of the fitted signal [s].
    measured, fitted : numpy.ndarray
        (L, N) decimated angles and the fitted model [rad].

    """

    modes: tuple
    window: tuple
    sample_rate: float
    residual_rms: float
    frequency_tolerance: float
    damping_tolerance: float
    t: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray

    @property
    def confident(self) -> tuple:
        """Return the modes that are not flagged uncertain."""
        return tuple(m for m in self.modes if not m.uncertain)

    def as_dict(self) -> dict:
        """Return the result as plain JSON-ready values (no arrays of samples)."""
        return {
            'modes': [{'natural_frequency': m.omega, 'damping_ratio': m.zeta,
                       'share': m.share, 'frequency_uncertainty': m.omega_sigma,
                       'damping_uncertainty': m.zeta_sigma,
                       'amplitudes': list(m.amplitudes), 'uncertain': m.uncertain}
                      for m in self.modes],
            'window': list(self.window),
            'sample_rate': self.sample_rate,
            'residual_rms': self.residual_rms,
            'frequency_tolerance': self.frequency_tolerance,
            'damping_tolerance': self.damping_tolerance,
        }


def uniform(record: Record) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the record on a uniform time grid (t, trolley, theta).

    ERA and the decimation need uniform samples; recorded stamps jitter, and messages
    get lost. A record within 1e-6 of uniform is returned as it is, otherwise it is
    interpolated (cubic spline) onto the grid of its median step.
    """
    t = record.t
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.max(np.abs(steps - dt)) <= 1e-6 * dt:
        return t, record.trolley, record.theta
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    spline = scipy.interpolate.make_interp_spline(
        t, np.column_stack([record.trolley, record.theta]), k=3)
    values = spline(grid)
    return grid, values[:, 0], values[:, 1:]


def free_response_start(t, trolley, theta) -> float:
    """Return the time after which the trolley no longer forces the pendulum [s].

    The forcing is the trolley's acceleration, estimated by a Savitzky-Golay second
    derivative over :data:`ACCELERATION_SPAN`. A sample is forced while that exceeds
    :data:`FORCING_FRACTION` of g times the largest swing; the free response starts
    half a smoothing span after the last forced sample. A record with no forced sample
    (it began after the move) starts at ``t[0]``.

    A servo-driven trolley is part of the modes: the payload pulls it to and fro, so it
    keeps accelerating in step with the swing after the move (on the 12 m crane of
    config/servo_pendulum.yaml by 6 % of g times the swing angle, over the bound above).
    That part is no forcing. It is what the angles and their rates explain linearly over
    the free response (each mode is a fixed combination of theta and theta' in every
    channel); so the acceleration left after a least-squares fit on them, from a first
    estimate of the start on (which errs late, never early), is tested again. Forcing
    during the move is not explained by it: the angles lag the trolley there.

    Parameters
    ----------
    t : numpy.ndarray
        (K,) uniform sample times [s].
    trolley : numpy.ndarray
        (K,) trolley position [m].
    theta : numpy.ndarray
        (K, N) cable angles [rad].

    Returns
    -------
    float
        The start of the free response [s].

    """
    dt = t[1] - t[0]
    span = max(7, 2 * int(round(0.5 * ACCELERATION_SPAN / dt)) + 1)
    if span >= t.size:
        return float(t[0])
    acceleration = scipy.signal.savgol_filter(trolley, span, 2, deriv=2, delta=dt)
    swing = float(np.max(np.ptp(theta, axis=0))) / 2.0
    start = _last_forced(acceleration, swing, span)
    # The swing-coupled part, fitted over the free part of the first estimate (at least
    # the last quarter of the record, so that the fit has samples to stand on).
    rate = scipy.signal.savgol_filter(theta, span, 2, deriv=1, delta=dt, axis=0)
    basis = np.column_stack([theta, rate, np.ones_like(t)])
    free = slice(min(start, 3 * t.size // 4), None)
    coefficients = scipy.linalg.lstsq(basis[free], acceleration[free])[0]
    start = _last_forced(acceleration - basis @ coefficients, swing, span)
    return float(t[start])


def _last_forced(acceleration, swing: float, span: int) -> int:
    """Return the index half a span after the last forced sample (0 if none is)."""
    acceleration = np.abs(acceleration)
    threshold = FORCING_FRACTION * GRAVITY * swing
    forced = np.flatnonzero(acceleration > threshold)
    if forced.size == 0:
        return 0
    return min(forced[-1] + span // 2, acceleration.size - 1)


def identify(record: Record, modes: int | None = None, window=None,
             max_frequency: float | None = None) -> Identification:
    """Identify the vibration modes in the free response of a record.

    Parameters
    ----------
    record : Record
        The recorded response.
    modes : int, optional
        Number of modes to fit (>= 1); default: chosen by the information criterion.
    window : sequence of float, optional
        ``(t0,)`` or ``(t0, t1)``: the analysed part [s]; default from the end of the
        move (see :func:`free_response_start`) to the end of the record.
    max_frequency : float, optional
        Highest frequency of interest [rad/s]; default: the highest one that stands out
        of the noise in the spectrum.

    Returns
    -------
    Identification
        The modes, their uncertainties and the fit.

    Raises
    ------
    IdentifyError
        For a window outside the record or too short, constant angles, or a record with
        no vibration above its noise.

    """
    if modes is not None and (int(modes) != modes or modes < 1):
        raise IdentifyError(f'--modes: expected an integer >= 1, got {modes}')
    signal = prepare(record, window, max_frequency)
    tw, yw, top = signal.t, signal.y, signal.top
    t0, t1 = signal.window
    fit = _select(tw - tw[0], yw, modes, top)
    result = _result(tw, yw, fit, (float(t0), float(t1)))
    if modes is None:
        # What the criterion kept but the fit cannot pin down, and that carries next to
        # nothing, is noise or nonlinear distortion (harmonics, a drifting frequency).
        keep = np.array([not (m.uncertain and m.share < NEGLIGIBLE_SHARE)
                         for m in result.modes])
        if 0 < np.count_nonzero(keep) < keep.size:
            order = np.argsort(fit.omega)[keep]
            fit = _fit(tw - tw[0], yw, fit.omega[order], fit.zeta[order], fit.weights)
            result = _result(tw, yw, fit, result.window)
    return result


@dataclass(frozen=True, eq=False)
class Signal:
    """The analysed part of a record: uniform, windowed, decimated.

    Attributes
    ----------
    t : numpy.ndarray
        (L,) uniform sample times [s].
    y : numpy.ndarray
        (L, N) cable angles [rad].
    top : float
        Highest frequency of interest [rad/s].
    window : tuple of float
        (start, end) of the window in the record [s].

    """

    t: np.ndarray
    y: np.ndarray
    top: float
    window: tuple


def prepare(record: Record, window=None, max_frequency: float | None = None) -> Signal:
    """Return the free response of a record, ready for identification.

    Steps 1 and 2 of the method (see the module): uniform samples, the window (given, or
    from :func:`free_response_start`), and the decimation to about
    :data:`SAMPLES_PER_PERIOD` samples per period of ``max_frequency`` (default: the
    highest frequency that stands out of the noise in the spectrum).

    Raises
    ------
    IdentifyError
        For a window outside the record or too short, constant angles, or no vibration
        above the noise.

    """
    t, trolley, theta = uniform(record)
    t0, t1 = _window(t, trolley, theta, window)
    inside = (t >= t0) & (t <= t1)
    if np.count_nonzero(inside) < MIN_SAMPLES:
        raise IdentifyError(f'record too short: the window {t0:g} s .. {t1:g} s holds '
                            f'{np.count_nonzero(inside)} samples, need at least {MIN_SAMPLES}')
    t, y = t[inside], theta[inside]
    if np.all(np.ptp(y, axis=0) == 0.0):
        raise IdentifyError('record: the theta columns are constant in the window: no '
                            'vibration to identify')
    dt = t[1] - t[0]
    top = _highest_frequency(y, dt) if max_frequency is None else float(max_frequency)
    if not (np.isfinite(top) and top > 0.0):
        raise IdentifyError(f'--max-frequency: expected a number > 0 rad/s, got {top}')
    tw, yw = _decimate(t, y, dt, top)
    return Signal(tw, yw, top, (float(t0), float(t1)))


def _window(t, trolley, theta, window):
    if window is None or len(window) == 0:
        return free_response_start(t, trolley, theta), float(t[-1])
    t0 = float(window[0])
    t1 = float(window[1]) if len(window) > 1 else float(t[-1])
    if not (np.isfinite(t0) and np.isfinite(t1) and t[0] <= t0 < t1 <= t[-1] + 1e-9):
        raise IdentifyError(f'--window: expected T0 < T1 within the record '
                            f'[{t[0]:g}, {t[-1]:g}] s, got {t0:g} .. {t1:g}')
    return t0, t1


def _highest_frequency(y, dt) -> float:
    """Return the highest angular frequency whose power stands out of the noise.

    Out of the noise: 20 dB over its floor, and no more than 60 dB under the strongest
    peak, so that a record without noise (a simulation) is still decimated.
    """
    f, power = scipy.signal.periodogram(y - y.mean(axis=0), fs=1.0 / dt,
                                        window='hann', axis=0)
    power = power.sum(axis=1)
    # The noise floor: the median over the upper half of the band, where lightly damped
    # modes of a record sampled well above them leave only their narrow peaks.
    floor = np.median(power[power.size // 2:])
    # 20 dB: the largest of some thousand bins of white noise stands about 10 dB over the
    # median, a well damped mode spreads its power over many bins.
    strong = np.flatnonzero(power > max(1e2 * floor, 1e-6 * float(np.max(power)), 1e-300))
    strong = strong[strong > 0]
    if strong.size == 0:
        raise IdentifyError('record: no vibration stands out of the noise in the theta '
                            'columns')
    # A little above the last strong bin, so that the decimation keeps the whole peak.
    return 2.0 * math.pi * f[strong[-1]] * 1.5


def _decimate(t, y, dt, top):
    """Low-pass and decimate to about SAMPLES_PER_PERIOD samples per fastest period."""
    factor = min(int(2.0 * math.pi / (top * dt * SAMPLES_PER_PERIOD)),
                 t.size // DECIMATED_SAMPLES)
    if factor <= 1:
        return t, y
    # resample_poly's FIR filter is linear-phase with its delay removed, so the samples
    # stay on the original clock; its start-up and run-out at both ends are trimmed.
    z = scipy.signal.resample_poly(y, 1, factor, axis=0, padtype='line')
    edge = 10
    tz = t[0] + factor * dt * np.arange(z.shape[0])
    return tz[edge:-edge], z[edge:-edge]


@dataclass(frozen=True)
class _Fit:
    omega: np.ndarray
    zeta: np.ndarray
    coefficients: np.ndarray  # (2 n + 2, N)
    jacobian: np.ndarray
    residual: np.ndarray  # (L, N)
    weights: np.ndarray  # (N,)


def _basis(t, omega, zeta) -> np.ndarray:
    """Return the (L, 2 n + 2) columns: a damped cos per mode, a damped sin per mode, 1, t."""
    # Clipped so that a trial step of the search to a strongly negative zeta stays finite.
    decay = np.exp(np.clip(-np.outer(t, zeta * omega), -700.0, 700.0))
    phase = np.outer(t, omega * _root(zeta))
    span = t[-1] if t[-1] > 0 else 1.0
    return np.column_stack([decay * np.cos(phase), decay * np.sin(phase),
                            np.ones_like(t), t / span])


def _root(zeta):
    # sqrt(1 - zeta^2), kept real if a trial step of the search overshoots zeta >= 1.
    return np.sqrt(np.clip(1.0 - zeta ** 2, 1e-12, None))


class _Projection:
    """The variable-projection residual of fixed data, and its Jacobian.

    For trial poles x = (omega, zeta) the amplitudes c solve the linear least squares
    problem ``basis(x) c = y``; the residual is ``(I - P) y`` with P the projection onto
    the basis. Its Jacobian is Kaufman's ``-(I - P) (d basis / dx) c``, which drops a
    term that vanishes at a zero residual: the Gauss-Newton steps stay as good, at the
    cost of one QR factorisation per evaluation instead of one per parameter.
    """

    def __init__(self, t, y):
        self.t, self.y = t, y

    def solve(self, x):
        n = x.size // 2
        basis = _basis(self.t, x[:n], x[n:])
        q, r = np.linalg.qr(basis)
        coefficients = scipy.linalg.lstsq(r, q.T @ self.y)[0]
        return basis, q, coefficients, self.y - basis @ coefficients

    def residual(self, x):
        return self.solve(x)[3].ravel()

    def jacobian(self, x):
        n = x.size // 2
        omega, zeta = x[:n], x[n:]
        basis, q, c, _ = self.solve(x)
        t = self.t[:, None]
        cos, sin = basis[:, :n], basis[:, n:2 * n]
        root = _root(zeta)
        slope = omega * zeta / root  # -d(omega_d)/d(zeta)
        # d(cos, sin)/d(omega) and d(cos, sin)/d(zeta), (L, n) each.
        dcos_w = -t * (zeta * cos + root * sin)
        dsin_w = -t * (zeta * sin - root * cos)
        dcos_z = -t * (omega * cos - slope * sin)
        dsin_z = -t * (omega * sin + slope * cos)
        columns = []
        for dcos, dsin in ((dcos_w, dsin_w), (dcos_z, dsin_z)):
            for k in range(n):
                v = np.outer(dcos[:, k], c[k]) + np.outer(dsin[:, k], c[n + k])
                columns.append(-(v - q @ (q.T @ v)).ravel())
        return np.column_stack(columns)


def _project(t, y, x):
    _, _, coefficients, residual = _Projection(t, y).solve(x)
    return coefficients, residual


def _weights(t, y, omega, zeta) -> np.ndarray:
    """Return 1 / RMS residual per channel of a linear fit at the given poles.

    Channels may differ in noise (sensors, or a record from another source): weighting
    each by its residual makes the fit the maximum-likelihood one for white noise.
    """
    _, r = _project(t, y, np.concatenate([omega, zeta]))
    rms = np.sqrt(np.mean(r * r, axis=0))
    return 1.0 / np.maximum(rms, 1e-6 * max(float(np.max(rms)), 1e-300))


def _fit(t, y, omega, zeta, weights=None) -> _Fit:
    """Fit shared poles to every channel by variable projection, from (omega, zeta)."""
    if weights is None:
        weights = _weights(t, y, omega, zeta)
    problem = _Projection(t, y * weights)
    n = omega.size
    # Levenberg-Marquardt, unbounded: a good start from ERA, and the basis stays real
    # for any trial zeta (see _root); a result outside [0, 1) is flagged, not hidden.
    solution = scipy.optimize.least_squares(problem.residual, np.concatenate([omega, zeta]),
                                            jac=problem.jacobian, method='lm',
                                            x_scale='jac', xtol=1e-12, ftol=1e-12)
    _, _, coefficients, residual = problem.solve(solution.x)
    return _Fit(solution.x[:n], solution.x[n:], coefficients / weights,
                problem.jacobian(solution.x), residual / weights, weights)


def era_modes(t, y, order, top):
    """Return the modes of an ERA model of the free response, strongest first.

    Parameters
    ----------
    t : numpy.ndarray
        (L,) uniform sample times [s].
    y : numpy.ndarray
        (L, N) free response of every channel.
    order : int
        Order of the ERA model (two states per mode).
    top : float
        Highest frequency of interest [rad/s]: poles above 1.5 times it are dropped.

    Returns
    -------
    omega, zeta : numpy.ndarray
        Natural frequencies [rad/s] and damping ratios of the oscillating poles in
        :data:`ERA_ZETA`, ranked by the strength of a linear fit of their amplitudes.

    """
    import control  # python-control imports slowly: only when identifying

    dt = t[1] - t[0]
    samples = t.size
    # The Hankel matrix spans the whole window in its columns (the more data in it, the
    # less noise bias), and has few block rows: eigensys_realization computes the full
    # left singular vectors, whose cost grows with the cube of the rows.
    rows = min(max(order, HANKEL_ROWS // y.shape[1]), samples // 2)
    columns = samples - 2 - rows
    data = (y - y.mean(axis=0)).T[:, None, :]
    system, _ = control.eigensys_realization(data, order, m=rows, n=columns)
    s = np.log(np.linalg.eigvals(system.A).astype(complex)) / dt
    s = s[s.imag > 0]
    omega = np.abs(s)
    zeta = -s.real / omega
    keep = (zeta > ERA_ZETA[0]) & (zeta < ERA_ZETA[1]) & (omega < 1.5 * top) & \
        (omega > 2.0 * math.pi / (t[-1] - t[0]))
    omega, zeta = omega[keep], zeta[keep]
    if omega.size == 0:
        return omega, zeta
    coefficients, _ = _project(t - t[0], y, np.concatenate([omega, zeta]))
    n = omega.size
    strength = np.sum(coefficients[:n] ** 2 + coefficients[n:2 * n] ** 2, axis=1)
    order = np.argsort(-strength)
    return omega[order], zeta[order]


def _bic(residual, poles: int, coefficients: int) -> float:
    """Return the Bayesian information criterion of a fit (weighted residual)."""
    samples = residual.size
    rss = float(np.sum(residual ** 2))
    return samples * math.log(max(rss, 1e-300) / samples) + \
        (2 * poles + coefficients) * math.log(samples)


def _fit_bic(fit: _Fit) -> float:
    return _bic(fit.residual * fit.weights, fit.omega.size, fit.coefficients.size)


def _eliminate(candidates, score, remove):
    """Drop the weakest candidate while that lowers the score; return the survivor.

    ``score(c)`` is the criterion of candidate c, ``remove(c)`` the candidate without
    its weakest mode (None when one mode is left).
    """
    best, best_score = candidates, score(candidates)
    while (trial := remove(best)) is not None:
        trial_score = score(trial)
        if trial_score > best_score:
            break
        best, best_score = trial, trial_score
    return best


def _select(t, y, modes, top) -> _Fit:
    """Fit the requested number of modes, or choose the number by BIC."""
    # ERA order: two states per mode, plus room for the offsets and for noise poles.
    order = 2 * (MAX_MODES if modes is None else modes) + 6
    order = min(order, y.shape[1] * (t.size // 3))
    omega, zeta = era_modes(t, y, order, top)
    if omega.size == 0:
        raise IdentifyError('record: no oscillating mode found in the theta columns')
    if modes is not None:
        omega, zeta = omega[:modes], zeta[:modes]
        if omega.size < modes:
            raise IdentifyError(f'--modes: the record shows only {omega.size} oscillating '
                                f'modes, {modes} asked for')
        return _fit(t, y, *_sorted(omega, zeta))
    # First with the ERA poles fixed (a linear fit each, cheap), then with fitted poles:
    # the few nonlinear fits start from a short list. ERA ranks strongest first.
    weights = _weights(t, y, omega, zeta)
    yw = y * weights

    def linear_score(count):
        x = np.concatenate([omega[:count], zeta[:count]])
        coefficients, residual = _project(t, yw, x)
        return _bic(residual, count, coefficients.size)

    count = _eliminate(min(omega.size, MAX_MODES), linear_score,
                       lambda c: c - 1 if c > 1 else None)

    def remove_weakest(fit):
        if fit.omega.size == 1:
            return None
        keep = np.arange(fit.omega.size) != int(np.argmin(_energies(t, fit)))
        return _fit(t, y, fit.omega[keep], fit.zeta[keep], fit.weights)

    start = _fit(t, y, *_sorted(omega[:count], zeta[:count]), weights)
    return _eliminate(start, _fit_bic, remove_weakest)


def _sorted(omega, zeta):
    order = np.argsort(omega)
    return omega[order], zeta[order]


def _energies(t, fit: _Fit) -> np.ndarray:
    """Return each mode's sum of squares over the window and every channel."""
    basis = _basis(t, fit.omega, fit.zeta)
    n = fit.omega.size
    return np.array([np.sum((basis[:, [k, n + k]] @ fit.coefficients[[k, n + k]]) ** 2)
                     for k in range(n)])


def _sigmas(fit: _Fit) -> tuple[np.ndarray, np.ndarray]:
    """Return the standard errors of (omega, zeta) from the Jacobian of the fit."""
    n = fit.omega.size
    dof = max(fit.residual.size - 2 * n - fit.coefficients.size, 1)
    variance = float(np.sum((fit.residual * fit.weights) ** 2)) / dof
    jtj = fit.jacobian.T @ fit.jacobian
    covariance = variance * np.linalg.pinv(jtj, rcond=1e-15)
    sigma = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    return sigma[:n], sigma[n:]


def _split_sigmas(t, y, fit: _Fit) -> tuple[np.ndarray, np.ndarray]:
    """Return the systematic part of the disagreement of the two halves of the window.

    Separate fits to the halves differ by noise, which their own Jacobians account for,
    and by whatever the model misses (a frequency that drifts with the amplitude, a
    forcing that has not quite died away). The excess of the squared difference over
    the two halves' variances is the second; half of its root is taken as a standard
    uncertainty of the whole-window values. A mode that one half does not resolve (its
    uncertainty there beyond the flag limits: it has decayed away, say) adds nothing:
    a fit to what is mostly noise is far from normal, and its Jacobian no guide.
    """
    half = t.size // 2
    fits = []
    for part in (slice(0, half), slice(half, None)):
        try:
            fits.append(_fit(t[part] - t[part][0], y[part], fit.omega, fit.zeta, fit.weights))
        except (ValueError, np.linalg.LinAlgError):
            return np.zeros_like(fit.omega), np.zeros_like(fit.zeta)
    (a, b), (sa, sb) = fits, [_sigmas(f) for f in fits]
    resolved = np.ones(fit.omega.size, dtype=bool)
    for f, (so, sz) in zip(fits, (sa, sb), strict=True):
        resolved &= (so <= OMEGA_LIMIT * f.omega) & (sz <= ZETA_LIMIT)
    excess = [np.sqrt(np.clip(d ** 2 - s1 ** 2 - s2 ** 2, 0.0, None))
              for d, s1, s2 in ((a.omega - b.omega, sa[0], sb[0]),
                                (a.zeta - b.zeta, sa[1], sb[1]))]
    return 0.5 * excess[0] * resolved, 0.5 * excess[1] * resolved


def _result(t, y, fit: _Fit, window) -> Identification:
    tr = t - t[0]
    n = fit.omega.size
    energies = _energies(tr, fit)
    shares = energies / max(float(np.sum(energies)), 1e-300)
    jo, jz = _sigmas(fit)
    so, sz = _split_sigmas(tr, y, fit) if tr.size >= 2 * MIN_SAMPLES else (jo * 0, jz * 0)
    omega_sigma, zeta_sigma = np.hypot(jo, so), np.hypot(jz, sz)
    amplitudes = np.hypot(fit.coefficients[:n], fit.coefficients[n:2 * n])
    order = np.argsort(fit.omega)
    modes = []
    for k in order:
        uncertain = bool(omega_sigma[k] > OMEGA_LIMIT * fit.omega[k]
                         or zeta_sigma[k] > ZETA_LIMIT
                         or not 0.0 - COVERAGE * zeta_sigma[k] <= fit.zeta[k] < 0.9)
        modes.append(IdentifiedMode(float(fit.omega[k]), float(fit.zeta[k]),
                                    float(shares[k]), float(omega_sigma[k]),
                                    float(zeta_sigma[k]),
                                    tuple(float(a) for a in amplitudes[k]), uncertain))
    confident = [m for m in modes if not m.uncertain]
    frequency_tolerance = COVERAGE * max((m.omega_sigma / m.omega for m in confident),
                                         default=0.0)
    damping_tolerance = COVERAGE * max((m.zeta_sigma for m in confident), default=0.0)
    fitted = y - fit.residual
    return Identification(tuple(modes), window, float(1.0 / (t[1] - t[0])),
                          float(np.sqrt(np.mean(fit.residual ** 2))),
                          float(frequency_tolerance), float(damping_tolerance),
                          t, y, fitted)
