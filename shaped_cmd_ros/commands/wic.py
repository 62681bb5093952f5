"""The Waveform Input Command (WIC), Sec. 2.2 of Alshaya and Alhazza (2022).

``g(s) = a_0 / 2 + sum_k a_k cos(2 pi k s) + b_k sin(2 pi k s)`` (Eq. 10 with s = t/tau).
The harmonics are orthogonal on [0, 1] and periodic, so f(tau) = f(0) and
f'(tau) = f'(0) hold by construction and only the conditions at s = 0 are imposed (Eq. 14).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shape import Family


@dataclass(frozen=True)
class FourierBasis:
    """``[1/2, cos(2 pi s), sin(2 pi s), ..., cos(2 pi m s), sin(2 pi m s)]`` on [0, 1]."""

    harmonics: int
    periodic: bool = True

    @property
    def size(self) -> int:
        """Return the number of coefficients, 2 m + 1."""
        return 2 * self.harmonics + 1

    def _kernel(self, s: np.ndarray, order: int):
        """Return (constant's column, complex kernel K) with cos = Re K, sin = Im K.

        K is exp(i w s) differentiated or integrated from 0 ``order`` times; derivatives
        and integrals commute with Re and Im, so one expression serves both columns.
        """
        w = 2.0 * np.pi * np.arange(1, self.harmonics + 1)
        e = np.exp(1j * np.multiply.outer(s, w))
        if order in (0, 1, 2):
            const = np.full_like(s, 0.5) if order == 0 else np.zeros_like(s)
            return const, (1j * w) ** order * e
        if order == -1:
            return 0.5 * s, (e - 1.0) / (1j * w)
        if order == -2:
            return 0.25 * s ** 2, (e - 1.0) / (1j * w) ** 2 - np.multiply.outer(s, 1.0 / (1j * w))
        raise ValueError(f'order {order} is not available')

    def vander(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        """Return the basis (order 0), d/ds (1, 2) or integrals from 0 (-1, -2) at ``s``."""
        const, k = self._kernel(np.asarray(s, dtype=float), order)
        out = np.empty(const.shape + (self.size,))
        out[..., 0] = const
        out[..., 1::2] = k.real
        out[..., 2::2] = k.imag
        return out

    def evaluate(self, coef: np.ndarray, s, order: int = 0) -> np.ndarray:
        """Return ``vander(s, order) @ coef`` at s (scalar or array), without the matrix."""
        const, k = self._kernel(np.asarray(s, dtype=float), order)
        return coef[0] * const + (k @ (coef[1::2] - 1j * coef[2::2])).real

    def bandwidth(self) -> float:
        """Return the highest harmonic's angular frequency, 2 pi m [rad per unit s]."""
        return 2.0 * np.pi * self.harmonics


def basis_for(conditions: int) -> FourierBasis:
    """Return the WIC basis for ``conditions`` residual rows: m = conditions / 2 + 1.

    With f(0) = 0, f'(0) = 0 and the integral that is square: N + 1 harmonics for N modes
    (Eq. 16).
    """
    if conditions % 2:
        raise ValueError('the WIC needs an even number of residual conditions')
    return FourierBasis(conditions // 2 + 1)


#: The WIC gains per excess term about half what the PIC does (quintuple pendulum, tau [s]
#: for excess 0/4/8/16/32: 1.114/1.103/1.090/1.066/1.048).
FAMILY = Family('wic', basis_for, term_step=2, minimum_time_excess=16)
