"""Linear command families on normalised time, and the conditions they must meet.

A shaped accelerate segment of length tau [s] that changes the velocity by U [m/s] is
``f(t) = (U / tau) g(t / tau)``, where the *shape* ``g`` on s in [0, 1] has unit integral.
``g`` is linear in its coefficients over a basis (Legendre polynomials for the PIC,
harmonics for the WIC), so every condition of the paper is one row of a linear system:

* zero residual vibration of a mode (Eq. 5 and 12), written from its definition: the
  modal state after the segment is ``Z = integral f(t) exp(lambda (tau - t)) dt`` with the
  pole ``lambda``, so ``Z / U = integral g(s) exp(mu (1 - s)) ds`` with ``mu = lambda tau``.
  ``|exp(mu (1 - s))| <= 1``: the rows are O(1) however many decades the modes span, where
  the textbook monomial form of Eq. 9 mixes tau^0 .. tau^(2N+5) and is singular in
  double precision beyond about five modes;
* zero derivative of the residual with respect to the frequency (Eq. 18): the same
  integral with the extra weight ``(1 - s)``;
* f and f' zero at both ends, and the unit integral (Eq. 8, 14, 15).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np

from ..modes import Modes
from .maxima import shape_maxima


class Basis(Protocol):
    """A finite basis of functions on s in [0, 1] with closed-form integrals."""

    size: int
    periodic: bool  # g(1) = g(0) and g'(1) = g'(0) for every coefficient vector

    def vander(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        """Return the (len(s), size) matrix of the basis at ``s``.

        ``order`` 0 is the functions, 1 and 2 their derivatives in s, -1 their integral
        from 0, -2 their second integral from 0.
        """

    def evaluate(self, coef: np.ndarray, s, order: int = 0) -> np.ndarray:
        """Return ``vander(s, order) @ coef`` for scalar or array s (fast for a few s)."""

    def bandwidth(self) -> float:
        """Return the highest angular frequency in s of the basis [rad per unit s]."""


@dataclass(frozen=True)
class Family:
    """A family of commands: its name, its basis, and how it takes excess terms.

    Attributes
    ----------
    name : str
        ``pic`` or ``wic``, for reports and messages.
    basis_for : callable
        ``basis_for(conditions) -> Basis``: the square basis for that many residual rows
        (asked for more rows, it gives exactly the extra terms).
    term_step : int
        Excess terms come in multiples of this (a harmonic of the WIC is two terms).
    minimum_time_excess : int
        Default excess terms of the minimum-time design (see
        :mod:`shaped_cmd_ros.optimal.minimum_time`).

    """

    name: str
    basis_for: Callable[[int], Basis]
    term_step: int = 1
    minimum_time_excess: int = 0


class SingularDesign(ValueError):
    """The conditions have no unique solution at this command length."""


@dataclass(frozen=True)
class Shape:
    """A unit-integral shape ``g(s) = vander(s) @ coefficients`` on s in [0, 1]."""

    basis: Basis
    coefficients: np.ndarray

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """Evaluate g (order 0), g' (1), its integral (-1) or second integral (-2) at s."""
        return self.basis.evaluate(self.coefficients, s, order)

    def peak(self, order: int = 0) -> float:
        """Return max |g| (or of its derivative/integrals) over [0, 1], to about 1e-10.

        Every local maximum of the grid that could be the highest is refined, so an
        interior maximum between grid points is found even where a grid point at an end
        is higher (see :func:`.maxima.shape_maxima`).
        """
        return float(np.max(self._maxima(order, 0)))

    def extrema(self, order: int = 0) -> tuple[float, float]:
        """Return (min, max) of g (or of its derivative/integrals) over [0, 1], as :meth:`peak`."""
        return -float(np.max(self._maxima(order, -1))), float(np.max(self._maxima(order, 1)))

    def _maxima(self, order: int, sign: int) -> np.ndarray:
        # One mechanism for every continuous maximum of a shape, the LP designs' too.
        return shape_maxima(self.basis, self.coefficients, order, sign)[1]


def _quadrature(basis: Basis, mu: np.ndarray, weight_power: int):
    """Return Gauss-Legendre nodes and weights on [0, 1] exact to rounding for the rows.

    The integrand is the basis (bandwidth b) times (1-s)^j exp(mu (1-s)): on [-1, 1] its
    Chebyshev coefficients fall off past degree about e |mu| / 4 + b / 2 + size, so this
    many nodes integrate it to machine precision (checked by node doubling in the tests).
    """
    scale = float(np.max(np.abs(mu))) if mu.size else 0.0
    if scale > MAX_OMEGA_TAU:
        raise SingularDesign(f'omega tau = {scale:.3g} rad exceeds {MAX_OMEGA_TAU:g}: the '
                             'command is too long for these modes')
    n = int(np.ceil(0.5 * (basis.size + weight_power + 0.75 * scale + basis.bandwidth()) + 24))
    # Round up so that a tau search reuses a handful of rules.
    return _gauss_legendre(-(-n // 32) * 32)


#: Largest |pole| * tau handled (the quadrature grows linearly with it).
MAX_OMEGA_TAU = 1e5


@lru_cache(maxsize=64)
def _gauss_legendre(n: int):
    from scipy.special import roots_legendre  # O(n), where numpy's leggauss is O(n^3)

    x, w = roots_legendre(n)
    return 0.5 * (x + 1.0), 0.5 * w


def residual_rows(basis: Basis, modes: Modes, tau: float, derivative: int = 0) -> np.ndarray:
    """Return the complex rows R with ``R @ c = Z / U`` for each mode.

    Parameters
    ----------
    basis : Basis
    modes : Modes
    tau : float
        Command length [s].
    derivative : int
        0 for the residual itself, 1 for its frequency derivative (Eq. 18) up to the
        non-zero factor ``d mu / d omega``.

    Returns
    -------
    numpy.ndarray
        Complex array (len(modes), basis.size).

    """
    mu = modes.poles * tau
    s, w = _quadrature(basis, mu, derivative)
    kernel = (1.0 - s) ** derivative * np.exp(np.outer(mu, 1.0 - s))   # (N, n)
    return (kernel * w) @ basis.vander(s)


def normalised_amplitude(z: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """Return ``omega sqrt(q^2 + (q'/omega)^2) / U`` from the modal state ``Z / U``.

    With ``Z = q' - conj(lambda) q`` (a first-order form of Eq. 1), ``q = Im Z / omega_d``
    and ``q' / omega = Re Z - zeta Im Z / sqrt(1 - zeta^2)``.
    """
    r = 1.0 / np.sqrt(1.0 - np.asarray(zeta) ** 2)
    return np.hypot(z.real - zeta * r * z.imag, r * z.imag)


def boundary_rows(basis: Basis) -> np.ndarray:
    """Return the rows of f(0), f(1), f'(0), f'(1) (all zero) and the integral (one).

    A periodic basis meets the conditions at s = 1 with those at s = 0, so they are
    left out rather than repeated (a repeated row would make the system singular).
    """
    ends = np.array([0.0]) if basis.periodic else np.array([0.0, 1.0])
    integral = basis.vander(np.array([1.0]), -1)
    return np.vstack([basis.vander(ends), basis.vander(ends, 1), integral])


def condition_rows(basis: Basis, modes: Modes, tau: float,
                   derivative_modes: Modes | None = None) -> np.ndarray:
    """Return the real equality rows: residuals, derivative residuals, then boundaries.

    The right-hand side is zero but for the last row (the unit integral).
    """
    rows = [residual_rows(basis, modes, tau)]
    if derivative_modes is not None and len(derivative_modes):
        rows.append(residual_rows(basis, derivative_modes, tau, derivative=1))
    z = np.vstack(rows)
    return np.vstack([z.real, z.imag, boundary_rows(basis)])


def solve_shape(basis: Basis, rows: np.ndarray, residual_count: int) -> Shape:
    """Solve the square system of :func:`condition_rows` for the unit-integral shape.

    Parameters
    ----------
    basis : Basis
    rows : numpy.ndarray
        From :func:`condition_rows`; the first ``residual_count`` rows are residuals.
    residual_count : int
        Number of residual rows (real and imaginary parts counted apiece).

    Notes
    -----
    Rows are equilibrated (each scaled to unit max norm) and solved by SVD least squares.
    High modes with a long tau give nearly dependent rows (each mostly constrains the
    shape's derivatives at s = 1): the solution is then not unique to rounding, but the
    minimum-norm one still meets every condition, and that is what is checked after the
    solve: every residual row (Z / U, i.e. the normalised residual) within 1e-11 and the
    end values within 1e-11 of the shape's scale.

    Raises
    ------
    SingularDesign
        When no shape meets the conditions at this tau (for instance a harmonic of the
        WIC that coincides with an undamped mode).

    """
    if rows.shape != (basis.size, basis.size):
        raise ValueError(f'{rows.shape[0]} conditions for {basis.size} terms')
    rhs = np.zeros(basis.size)
    rhs[-1] = 1.0
    scale = np.max(np.abs(rows), axis=1)
    coef = np.linalg.lstsq(rows / scale[:, None], rhs / scale, rcond=1e-15)[0]
    miss = np.abs(rows @ coef - rhs)
    size = max(1.0, float(np.max(np.abs(rows[residual_count:]) @ np.abs(coef))))
    if not (np.all(miss[:residual_count] <= 1e-11)
            and np.all(miss[residual_count:] <= 1e-11 * size)):
        raise SingularDesign(f'no shape meets the conditions (worst miss {np.max(miss):.1e})')
    return Shape(basis, coef)
