"""The Polynomial Input Command (PIC), Sec. 2.1 of Alshaya and Alhazza (2022).

The paper writes the polynomial in monomials t^k (Eq. 2) and solves Eq. 9. Here the same
polynomial is expanded in Legendre polynomials of ``x = 2 s - 1``: an orthogonal basis
whose values, derivatives and integrals are evaluated by stable recurrences, so the
design stays exact to rounding for tens of modes (see :mod:`.shape`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as leg

from .shape import Family


@dataclass(frozen=True)
class LegendreBasis:
    """Legendre polynomials ``P_k(2 s - 1)``, k = 0 .. size - 1, on s in [0, 1]."""

    size: int
    periodic: bool = False

    def vander(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        """Return the basis (order 0), d/ds (1, 2) or integrals from 0 (-1, -2) at ``s``."""
        x = 2.0 * np.asarray(s, dtype=float) - 1.0
        if order == 0:
            return leg.legvander(x, self.size - 1)
        coef = _transform(self.size, order)
        return leg.legvander(x, coef.shape[0] - 1) @ coef

    def evaluate(self, coef: np.ndarray, s, order: int = 0) -> np.ndarray:
        """Return ``vander(s, order) @ coef`` by Clenshaw's recurrence (no matrix)."""
        series = coef if order == 0 else _transform(self.size, order) @ coef
        return leg.legval(2.0 * np.asarray(s, dtype=float) - 1.0, series)

    def bandwidth(self) -> float:
        """Return 0: a polynomial has no oscillation of its own beyond its degree."""
        return 0.0


@lru_cache(maxsize=128)
def _transform(size: int, order: int) -> np.ndarray:
    """Return the Legendre coefficients of each basis polynomial's derivative or integral."""
    eye = np.eye(size)
    if order > 0:
        coef = leg.legder(eye, order, scl=2.0, axis=0)  # d/ds = 2 d/dx
    else:
        coef = leg.legint(eye, -order, scl=0.5, lbnd=-1.0, axis=0)  # from s = 0; ds = dx / 2
    coef.setflags(write=False)
    return coef


def basis_for(conditions: int) -> LegendreBasis:
    """Return the PIC basis for ``conditions`` residual rows: order m = conditions + 4.

    With the four end conditions and the integral that is a square system: for N modes
    and no derivative constraints, m = 2N + 4 as in Eq. 9.
    """
    return LegendreBasis(conditions + 5)


#: tau falls steeply with the first few excess terms and slowly after (quintuple
#: pendulum, tau [s] for excess 0/4/8/16/32: 1.093/1.050/1.043/1.030/1.020), while the
#: design time grows with the basis (about 0.5 s at 8, 2.5 s at 32).
FAMILY = Family('pic', basis_for, term_step=1, minimum_time_excess=8)
