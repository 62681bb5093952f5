"""Classical input shapers: impulse sequences that cancel lightly damped modes.

A shaper is the impulse train ``S(t) = sum_i A_i delta(t - t_i)``; convolving a reference
with it gives ``u(t) = sum_i A_i r(t - t_i)`` (Singh & Vyhlidal, Eq. 1-2).  For a mode
``(omega, zeta)`` its residual vibration (Eq. 6-8) is

    V = exp(-zeta omega t_n) |sum_i A_i exp(zeta omega t_i) exp(j omega_d t_i)|,
    omega_d = omega sqrt(1 - zeta**2),

the fraction of the vibration an unshaped step leaves.  This equals
``|S(-zeta omega - j omega_d)| exp(-zeta omega t_n)``; the review's Eq. 10 prints the
exponent as ``+zeta omega t_n``, which disagrees with Eq. 6 by ``exp(2 zeta omega t_n)``.

ZV and ZVD are the first two powers of the ZV (Posicast) shaper, ZVD being ZV convolved
with itself (Singh & Vadali, 1993).  EI (Singhose et al., 1994) is solved from its
definition with :mod:`scipy.optimize`; see :func:`ei`.
"""

import math
from dataclasses import dataclass
from functools import lru_cache, reduce

import numpy as np
from scipy import optimize


@dataclass(frozen=True, eq=False)
class Shaper:
    """An impulse sequence with unit static gain.

    Attributes
    ----------
    amplitudes : np.ndarray
        Impulse amplitudes ``A_i`` [-], summing to 1.
    times : np.ndarray
        Impulse times ``t_i`` [s], strictly ascending, the first one 0.

    Notes
    -----
    Both arrays are stored as read-only float copies.  ``eq=False`` because equality of
    array fields is elementwise; compare the arrays explicitly.

    """

    amplitudes: np.ndarray
    times: np.ndarray

    def __post_init__(self):
        """Validate and freeze the arrays; raise ``ValueError`` naming the bad field."""
        amplitudes = np.array(self.amplitudes, dtype=float)
        times = np.array(self.times, dtype=float)
        if amplitudes.ndim != 1 or amplitudes.size == 0:
            raise ValueError("amplitudes must be a non-empty 1-D array")
        if times.shape != amplitudes.shape:
            raise ValueError(f"times must have the shape of amplitudes {amplitudes.shape}")
        if not np.all(np.isfinite(amplitudes)):
            raise ValueError("amplitudes must be finite")
        if not np.all(np.isfinite(times)):
            raise ValueError("times must be finite")
        if times[0] != 0.0 or np.any(np.diff(times) <= 0.0):
            raise ValueError("times must start at 0 and be strictly ascending")
        if abs(amplitudes.sum() - 1.0) > 1e-9:
            raise ValueError(f"amplitudes must sum to 1 (they sum to {amplitudes.sum()!r})")
        amplitudes.flags.writeable = False
        times.flags.writeable = False
        object.__setattr__(self, "amplitudes", amplitudes)
        object.__setattr__(self, "times", times)

    @property
    def duration(self) -> float:
        """Time of the last impulse [s]: the delay the shaper adds to a move."""
        return float(self.times[-1])


def _check_mode(omega, zeta):
    """Return ``(omega, zeta)`` as floats, raising ``ValueError`` naming a bad argument."""
    omega, zeta = float(omega), float(zeta)
    if not (math.isfinite(omega) and omega > 0.0):
        raise ValueError(f"omega must be finite and > 0 rad/s, got {omega!r}")
    if not 0.0 <= zeta < 1.0:
        raise ValueError(f"zeta must satisfy 0 <= zeta < 1, got {zeta!r}")
    return omega, zeta


def _damped_period(omega, zeta):
    """Damped period ``Td = 2 pi / (omega sqrt(1 - zeta**2))`` [s]."""
    return 2.0 * math.pi / (omega * math.sqrt(1.0 - zeta * zeta))


def _zv_power(omega, zeta, order):
    """Return the ``order``-th convolution power of ZV, in closed form.

    The amplitudes are the binomial expansion of ``(1 + K e^{-s Td/2})**order``, normalised,
    with ``K = exp(-zeta pi / sqrt(1 - zeta**2))``; the impulses are ``Td/2`` apart.
    """
    omega, zeta = _check_mode(omega, zeta)
    k = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    weights = np.array([math.comb(order, i) * k**i for i in range(order + 1)])
    times = 0.5 * _damped_period(omega, zeta) * np.arange(order + 1)
    return Shaper(weights / weights.sum(), times)


def zv(omega: float, zeta: float) -> Shaper:
    """Zero-vibration (Posicast) shaper: two impulses, ``V = 0`` at the design mode.

    Parameters
    ----------
    omega : float
        Natural frequency of the mode [rad/s], > 0.
    zeta : float
        Damping ratio of the mode [-], 0 <= zeta < 1.

    Returns
    -------
    Shaper
        Amplitudes ``[1, K] / (1 + K)`` at times ``[0, Td/2]`` [s].

    Raises
    ------
    ValueError
        If ``omega`` or ``zeta`` is out of range or NaN.

    """
    return _zv_power(omega, zeta, 1)


def zvd(omega: float, zeta: float) -> Shaper:
    """Zero-vibration-derivative shaper: ``V = dV/domega = 0`` at the design mode.

    Parameters
    ----------
    omega : float
        Natural frequency of the mode [rad/s], > 0.
    zeta : float
        Damping ratio of the mode [-], 0 <= zeta < 1.

    Returns
    -------
    Shaper
        Amplitudes ``[1, 2K, K**2] / (1 + K)**2`` at times ``[0, Td/2, Td]`` [s].

    Raises
    ------
    ValueError
        If ``omega`` or ``zeta`` is out of range or NaN.

    """
    return _zv_power(omega, zeta, 2)


def _modal_terms(times, omega, zeta):
    """Per-impulse complex residual phasors, shape ``omega.shape + times.shape``.

    Term ``i`` is ``exp(zeta omega (t_i - t_n) + j omega_d t_i)``: impulse ``i``'s vibration
    seen at the last impulse, relative to a unit step at 0 (Eq. 6-8).
    """
    omega = np.asarray(omega, dtype=float)[..., None]
    zeta = np.asarray(zeta, dtype=float)[..., None]
    pole = zeta + 1j * np.sqrt(1.0 - zeta * zeta)
    # Shifting by t_n keeps every exponent's real part <= 0, so nothing overflows.
    return np.exp(omega * (pole * times - zeta * times[-1]))


def residual(shaper: Shaper, omega, zeta):
    """Residual vibration ``V(omega, zeta)`` of a shaper (Eq. 6 of Singh & Vyhlidal).

    Parameters
    ----------
    shaper : Shaper
        The impulse sequence.
    omega : float or array_like
        Natural frequencies of the evaluated mode [rad/s], finite and >= 0.
    zeta : float or array_like
        Damping ratios [-], 0 <= zeta < 1, broadcast against ``omega``.

    Returns
    -------
    numpy.ndarray or numpy.float64
        ``V`` [-] with the broadcast shape of ``omega`` and ``zeta``: the residual vibration
        amplitude after the last impulse as a fraction of an unshaped step's (1 for the
        identity shaper; <= 1 for any shaper with non-negative amplitudes).

    Raises
    ------
    ValueError
        If ``omega`` or ``zeta`` is out of range or NaN.

    """
    omega, zeta = np.broadcast_arrays(np.asarray(omega, float), np.asarray(zeta, float))
    if not np.all(np.isfinite(omega) & (omega >= 0.0)):
        raise ValueError("omega must be finite and >= 0 rad/s")
    if not np.all((zeta >= 0.0) & (zeta < 1.0)):
        raise ValueError("zeta must satisfy 0 <= zeta < 1")
    return np.abs(_modal_terms(shaper.times, omega, zeta) @ shaper.amplitudes)[()]


# Continuation step in zeta for the EI solve: 0.05 already converges for vtol <= 0.15,
# the smaller step leaves margin and follows the family further (zeta 0.6 at 5 %).
_EI_ZETA_STEP = 0.02


def _ei_conditions(x, zeta, vtol):
    """EI defining equations in units where the design frequency is 1 rad/s.

    ``x = [A1, A2, t2, t3, w_lo, w_hi]`` (``A3 = 1 - A1 - A2``): the residual phasor vanishes
    at ``w_lo`` and ``w_hi`` (real and imaginary parts), ``V(1)**2 = vtol**2`` and
    ``d(V**2)/dw (1) = 0``.
    """
    a1, a2, t2, t3, w_lo, w_hi = x
    amplitudes = np.array([a1, a2, 1.0 - a1 - a2])
    times = np.array([0.0, t2, t3])
    zeros = _modal_terms(times, np.array([w_lo, w_hi]), zeta) @ amplitudes
    terms = _modal_terms(times, 1.0, zeta)
    pole = zeta + 1j * math.sqrt(1.0 - zeta * zeta)
    phasor = terms @ amplitudes
    slope = terms @ (amplitudes * (pole * times - zeta * t3))
    return [
        zeros[0].real,
        zeros[0].imag,
        zeros[1].real,
        zeros[1].imag,
        abs(phasor) ** 2 - vtol**2,
        (phasor.conjugate() * slope).real,
    ]


@lru_cache(maxsize=256)
def _ei_unit(zeta, vtol):
    """EI amplitudes and times for a 1 rad/s mode, by continuation in ``zeta`` from 0.

    Returns ``(amplitudes, times)`` as tuples, or raises ``ValueError`` where the
    three-impulse EI does not exist (heavier damping with larger ``vtol``).
    """
    # Undamped closed form [(1+V)/4, (1-V)/2, (1+V)/4] at [0, pi, 2 pi]: its phasor is
    # e^{-j pi w} (A2 + 2 A1 cos(pi w)), zero where cos(pi w) = -(1 - V) / (1 + V).
    w_zero = math.acos(-(1.0 - vtol) / (1.0 + vtol)) / math.pi
    x = np.array([(1 + vtol) / 4, (1 - vtol) / 2, math.pi, 2 * math.pi, w_zero, 2 - w_zero])
    steps = max(1, math.ceil(zeta / _EI_ZETA_STEP))
    for z in np.linspace(0.0, zeta, steps + 1)[1:]:
        sol = optimize.root(
            _ei_conditions, x, args=(z, vtol), method="hybr", options={"xtol": 1e-12}
        )
        # Judge by the conditions, not by sol.success: from a start that already meets
        # them (zeta ~ 1e-8) hybr reports "no progress" on a valid root.
        if np.max(np.abs(sol.fun)) > 1e-10:
            raise ValueError(f"no EI shaper found for zeta={zeta!r}, vtol={vtol!r}")
        x = sol.x
    a1, a2, t2, t3, w_lo, w_hi = x
    amplitudes = np.array([a1, a2, 1.0 - a1 - a2])
    times = np.array([0.0, t2, t3])
    band = np.linspace(w_lo, w_hi, 1001)
    hump = np.abs(_modal_terms(times, band, zeta) @ amplitudes).max()
    ordered = 0 < t2 < t3 and w_lo < 1 < w_hi
    if np.any(amplitudes <= 0) or not ordered or hump > vtol * (1 + 1e-9):
        raise ValueError(f"no EI shaper found for zeta={zeta!r}, vtol={vtol!r}")
    return tuple(amplitudes), tuple(times)


def ei(omega: float, zeta: float, vtol: float = 0.05) -> Shaper:
    """Extra-insensitive shaper (Singhose et al., 1994): three positive impulses.

    Solved from its definition rather than a curve fit: the residual vibration equals
    ``vtol`` at the design mode with zero slope in ``omega`` there (the hump of the
    insensitivity curve sits on the design mode), and vanishes at two frequencies
    ``w_lo < omega < w_hi``; between those ``V <= vtol``.  That is six equations in
    ``A1, A2, t2, t3, w_lo, w_hi``, solved with :func:`scipy.optimize.root` from the
    undamped closed form ``[(1+V)/4, (1-V)/2, (1+V)/4]`` at ``[0, Td/2, Td]`` and continued
    in ``zeta``.

    Parameters
    ----------
    omega : float
        Natural frequency of the mode [rad/s], > 0.
    zeta : float
        Damping ratio of the mode [-], 0 <= zeta < 1.
    vtol : float, optional
        Tolerable residual vibration [-], 0 < vtol < 1 (default 5 %).

    Returns
    -------
    Shaper
        Three impulses.  For ``zeta = 0`` the duration is ``Td``; with damping it is slightly
        shorter (about ``0.998 Td`` at ``zeta = 0.05`` and ``0.977 Td`` at ``zeta = 0.3``
        for 5 %), whereas Singhose's curve fit fixes it at ``Td``.

    Raises
    ------
    ValueError
        If an argument is out of range or NaN, or if no EI exists for this ``zeta`` and
        ``vtol`` (it does for ``zeta <= 0.3`` with ``vtol <= 0.15`` and for ``zeta <= 0.6``
        with ``vtol = 0.05``).

    """
    omega, zeta = _check_mode(omega, zeta)
    vtol = float(vtol)
    if not 0.0 < vtol < 1.0:
        raise ValueError(f"vtol must satisfy 0 < vtol < 1, got {vtol!r}")
    amplitudes, times = _ei_unit(zeta, vtol)
    return Shaper(np.array(amplitudes), np.array(times) / omega)


def _merge(amplitudes, times):
    """Sort impulses and sum those closer than 1e-12 of the span, at their mean time.

    The amplitude-weighted mean time keeps the group's first moment, so the merge changes
    a mode's residual only at second order in the time shift (keeping the earliest time
    shifted it at first order: 2e-11 for two modes 1e-5 apart in damping).
    """
    order = np.argsort(times, kind="stable")
    amplitudes, times = amplitudes[order], times[order]
    tol = 1e-12 * times[-1]
    starts = np.flatnonzero(np.concatenate(([True], np.diff(times) > tol)))
    merged = np.add.reduceat(amplitudes, starts)
    return merged, np.add.reduceat(amplitudes * times, starts) / merged


def convolve(*shapers: Shaper) -> Shaper:
    """Convolve shapers: the result cancels every mode any of them cancels.

    Parameters
    ----------
    *shapers : Shaper
        At least one shaper.

    Returns
    -------
    Shaper
        Impulses at all sums of one time from each shaper [s], with the products of the
        matching amplitudes; times coinciding within 1e-12 of the duration are merged.
        Since its transfer function is the product, so is its residual vibration.

    Raises
    ------
    ValueError
        If no shaper is given.

    """
    if not shapers:
        raise ValueError("shapers: at least one shaper is required")

    def pair(a, b):
        amplitudes = np.multiply.outer(a.amplitudes, b.amplitudes).ravel()
        times = np.add.outer(a.times, b.times).ravel()
        return Shaper(*_merge(amplitudes, times))

    return reduce(pair, shapers)


def multi_mode(design, omegas, zetas, **kw) -> Shaper:
    """Multi-mode shaper (MMZV, MMZVD, ...): one ``design`` shaper per mode, convolved.

    Parameters
    ----------
    design : callable
        The single-mode design, ``design(omega, zeta, **kw) -> Shaper``:
        :func:`zv`, :func:`zvd` or :func:`ei`.
    omegas : array_like
        Natural frequencies of the modes [rad/s], each > 0.
    zetas : float or array_like
        Damping ratios [-], broadcast against ``omegas``.
    **kw
        Passed to the single-mode design (e.g. ``vtol`` for ``'ei'``).

    Returns
    -------
    Shaper
        The convolution of the per-mode shapers.

    Raises
    ------
    ValueError
        If there are no modes, or a mode is out of range.

    """
    omegas, zetas = np.broadcast_arrays(np.atleast_1d(omegas), np.atleast_1d(zetas))
    if omegas.ndim != 1 or omegas.size == 0:
        raise ValueError("omegas must be a non-empty 1-D array")
    return convolve(*(design(w, z, **kw) for w, z in zip(omegas, zetas, strict=True)))
