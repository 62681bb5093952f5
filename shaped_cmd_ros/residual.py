"""Residual vibration of sampled acceleration signals, independent of any design.

For a mode (omega, zeta) the complex state ``z = q' - conj(lambda) q`` obeys the
first-order equation ``z' = lambda z + f`` (Eq. 1 with the pole lambda). Between two
samples the input is held (``zoh``, what an actuator given setpoints does) or linearly
interpolated (``foh``); either way the update over a step h is exact:

    z[k+1] = exp(lambda h) z[k] + b0 f[k] + b1 f[k+1]

so the state after the signal is a sum of samples times powers of exp(lambda h), computed
here in one vectorised pass. The residual is the amplitude ``sqrt(q^2 + (q'/omega)^2)``
of Eq. 17 once the signal has ended, as a fraction of U / omega, what an unshaped
velocity step of the same U leaves (the README's definition of residual vibration).
"""

from __future__ import annotations

import numpy as np

from .commands.shape import normalised_amplitude
from .modes import Modes


def _phi(x: np.ndarray, k: int) -> np.ndarray:
    """Return phi_k(x) = (exp(x) - sum_{j<k} x^j / j!) / x^k, accurate for small |x|.

    The closed form cancels catastrophically for |x| << 1 (lambda h is small at high
    sample rates), so a Taylor series takes over there.
    """
    x = np.asarray(x, dtype=complex)
    out = np.empty_like(x)
    small = np.abs(x) < 0.1
    xs = x[small]
    term = np.ones_like(xs) / np.prod(np.arange(1, k + 1))
    acc = term.copy()
    for j in range(1, 20):
        term = term * xs / (k + j)
        acc = acc + term
    out[small] = acc
    xl = x[~small]
    tail = sum(xl ** j / np.prod(np.arange(1, j + 1)) for j in range(k))
    out[~small] = (np.exp(xl) - tail) / xl ** k
    return out


def modal_state(acceleration, dt: float, modes: Modes, hold: str = 'zoh') -> np.ndarray:
    """Return z of every mode after the sampled signal has been applied from rest.

    Parameters
    ----------
    acceleration : array_like
        Samples f[0..n-1] [m/s^2] at t_k = k dt, starting at rest.
    dt : float
        Sample period [s].
    modes : Modes
    hold : {'zoh', 'foh'}
        ``zoh``: f[k] held on [t_k, t_k+1) for each of the n samples (the state is taken
        at n dt). ``foh``: linear between samples (the state is taken at (n-1) dt).

    Returns
    -------
    numpy.ndarray
        Complex z [m/s] per mode.

    """
    f = np.asarray(acceleration, dtype=float)
    n = f.size
    x = modes.poles[:, None] * dt
    j = np.arange(n)
    if hold == 'zoh':
        # z[n] = sum_k exp(x (n-1-k)) b f[k], b = h phi_1(x).
        weights = dt * _phi(x, 1) * np.exp(x * (n - 1 - j))
    elif hold == 'foh':
        # z[n-1] = sum_k exp(x (n-2-k)) (b0 f[k] + b1 f[k+1]) with b0 = h (phi_1 - phi_2),
        # b1 = h phi_2 for the ramp from f[k] to f[k+1]: collect the weight of each f[j].
        p1, p2 = _phi(x, 1), _phi(x, 2)
        weights = np.zeros((len(modes), n), dtype=complex)
        weights[:, :-1] += dt * (p1 - p2) * np.exp(x * (n - 2 - j[:-1]))
        weights[:, 1:] += dt * p2 * np.exp(x * (n - 1 - j[1:]))
    else:
        raise ValueError(f"hold must be 'zoh' or 'foh', got {hold!r}")
    # Powers come from exp(x m) directly, not repeated products: no error build-up.
    return weights @ f


def residual(acceleration, dt: float, modes: Modes, velocity: float | None = None,
             hold: str = 'zoh') -> np.ndarray:
    """Return the residual amplitude of each mode over U / omega after the signal.

    Parameters
    ----------
    acceleration, dt, modes, hold
        As :func:`modal_state`.
    velocity : float, optional
        U [m/s] of the normalisation; by default the signal's own velocity change, which
        suits an accelerate segment (a rest-to-rest move must pass its cruise velocity).

    Returns
    -------
    numpy.ndarray
        Dimensionless residual per mode: 1 for an unshaped velocity step of U.

    """
    f = np.asarray(acceleration, dtype=float)
    if velocity is None:
        velocity = float(np.sum(f) * dt if hold == 'zoh' else np.trapezoid(f, dx=dt))
    if velocity == 0.0:
        raise ValueError('the velocity change U of the normalisation is zero; pass velocity')
    z = modal_state(f, dt, modes, hold)
    return normalised_amplitude(z / abs(velocity), modes.zeta)


def quadrature_grid(duration: float, fastest: float, breakpoints=()):
    """Return nodes t [s] and weights of a composite Gauss-Legendre rule on [0, duration].

    16 nodes on panels of at most 0.5 rad of the fastest pole ``fastest`` [1/s] and at
    most duration / 64, that never straddle a breakpoint: for signals smooth between
    breakpoints, times exponentials of poles up to ``fastest``, exact to rounding.
    """
    knots = np.unique(np.clip(np.concatenate([[0.0, duration], breakpoints]), 0.0, duration))
    pieces = np.diff(knots)
    counts = np.maximum(np.ceil(np.maximum(pieces * fastest / 0.5, 64.0 * pieces / duration)),
                        1).astype(int)
    edges = np.concatenate([k0 + np.arange(n) * h / n
                            for k0, h, n in zip(knots[:-1], pieces, counts, strict=True)]
                           + [[duration]])
    x, w = np.polynomial.legendre.leggauss(16)
    half = 0.5 * np.diff(edges)[:, None]
    return (edges[:-1, None] + half * (x + 1.0)).ravel(), (half * w).ravel()


def amplitudes(t, weighted_f, duration: float, poles, zeta, velocity: float) -> np.ndarray:
    """Return the residual over U / omega of each pole from quadrature data.

    ``weighted_f`` is the quadrature weights times f(t) on the nodes ``t``; the poles
    (and their damping ratios) may be any flat arrays, so that many frequency-scaled
    copies of the modes are evaluated in one matrix product.
    """
    z = np.exp(np.outer(poles, duration - t)) @ weighted_f
    return normalised_amplitude(z / abs(velocity), zeta)


def continuous_residual(func, duration: float, modes: Modes, velocity: float,
                        breakpoints=()) -> np.ndarray:
    """Return the residual of each mode over U / omega after a continuous signal.

    ``Z = integral f(t) exp(lambda (T - t)) dt`` by :func:`quadrature_grid`: it shares
    nothing with the designs' own (global, normalised-time) quadrature nor with the
    sampled evaluator.

    Parameters
    ----------
    func : callable
        Vectorised acceleration f(t) [m/s^2] on [0, duration], smooth between breakpoints.
    duration : float
        T [s].
    modes : Modes
    velocity : float
        U [m/s] of the normalisation.
    breakpoints : sequence of float
        Times [s] where f or its derivatives may jump (segment boundaries).

    """
    t, w = quadrature_grid(duration, float(np.max(np.abs(modes.poles))), breakpoints)
    return amplitudes(t, w * np.asarray(func(t), dtype=float), duration, modes.poles,
                      modes.zeta, velocity)


def move_residual(move, modes: Modes, velocity: float) -> np.ndarray:
    """Return the residual of each mode over U / omega once ``move`` has ended, exactly.

    The continuous acceleration of the move (no sampling), integrated segment by segment
    with :func:`continuous_residual`.
    """
    if move.duration == 0.0:
        return np.zeros(len(modes))
    return continuous_residual(lambda t: move.sample(t)[2], move.duration, modes, velocity,
                               move.starts)


def modal_response(acceleration, dt: float, modes: Modes) -> np.ndarray:
    """Return q(t_k) of every mode under the sampled signal held between samples, from rest.

    Each mode ``q'' + 2 zeta omega q' + omega^2 q = f`` with f[k] held on [t_k, t_k+1)
    (``zoh``, as :func:`modal_state`), by the same exact update of ``z = q' - conj(lambda)
    q`` run as a recursive filter: exact for the held signal, to rounding.

    Parameters
    ----------
    acceleration : array_like
        (K,) samples f[k] [m/s^2] at t_k = k dt.
    dt : float
        Sample period [s].
    modes : Modes

    Returns
    -------
    numpy.ndarray
        (K, M) q [m] at t_0..t_{K-1} (q(t_0) = 0), one column per mode.

    """
    import scipy.signal

    f = np.asarray(acceleration, dtype=float)
    x = modes.poles * dt
    gain = dt * _phi(x, 1)
    # z[k+1] = exp(x) z[k] + gain f[k]; q = Im z / omega_d.
    z = np.stack([scipy.signal.lfilter([0.0, b], [1.0, -np.exp(xi)], f)
                  for xi, b in zip(x, gain, strict=True)], axis=-1)
    return z.imag / modes.poles.imag
