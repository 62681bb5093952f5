"""The linear-programming exchange method behind the designs with excess terms.

The designs (:mod:`.minimum_time`, :mod:`.band`) are semi-infinite: a bound at every s in
[0, 1] and at every frequency of a band. An LP over finitely many nodes relaxes them;
the continuous maxima of its solution are then located and refined
(:mod:`..commands.maxima`), and nodes are added where a bound is exceeded, until the
continuous check passes. Here: the enlarged bases, the LP itself (HiGHS through
:func:`scipy.optimize.linprog`, over a working set of its rows, each row scaled to unit
max norm), the projection of a solution back onto its equalities, and the working set of
s nodes that both designs share. Everything is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from ..commands.maxima import shape_maxima
from ..commands.shape import Basis, Family
from ..design import DesignError
from ..modes import Modes

#: LP nodes in s per basis term for |g| and for |G|, before any exchange. G is smoother.
S_NODES_PER_TERM = 8


V_NODES_PER_TERM = 2


#: Exchange rounds before a command length is given up as infeasible.
MAX_ROUNDS = 12


#: Violation of a scaled LP row above which it joins the working set.
ROW_SLACK = 1e-9


#: Velocity overshoot [fraction of U] above which nodes are added for 0 <= G <= 1, and up to
#: which U is lowered instead: above HiGHS's feasibility tolerance (1e-7 on the scaled
#: rows), which a node's row may be off by.
VELOCITY_SLACK = 2e-7


def enlarged_basis(family: Family, conditions: int, excess: int) -> Basis:
    """Return the PIC or WIC basis for ``conditions`` residual rows plus ``excess`` terms.

    Parameters
    ----------
    family : Family
        The PIC or WIC family.
    conditions : int
        Residual rows of the square design (real and imaginary parts counted apiece).
    excess : int
        Terms beyond the square design, >= 0; for the WIC even (a harmonic per two).

    Raises
    ------
    DesignError
        For an invalid ``excess``.

    """
    if excess < 0 or excess % family.term_step:
        raise DesignError(f'excess must be >= 0 (and even for the wic), got {excess}')
    # Each family's square rule, asked for more conditions, gives exactly the extra terms.
    return family.basis_for(conditions + excess)


def chebyshev_nodes(lo: float, hi: float, count: int) -> np.ndarray:
    """Return ``count`` Chebyshev-Lobatto nodes of [lo, hi], ascending (review Eq. 18)."""
    if count == 1 or hi == lo:
        return np.array([0.5 * (lo + hi)])
    k = np.arange(count)
    return 0.5 * (hi + lo) - 0.5 * (hi - lo) * np.cos(np.pi * k / (count - 1))


def polish(rows: np.ndarray, rhs: np.ndarray, coef: np.ndarray,
            residual_count: int) -> np.ndarray | None:
    """Return ``coef`` moved onto the equalities exactly, or None where that fails.

    The LP meets its equalities to its feasibility tolerance (about 1e-7); the
    minimum-norm correction brings them to rounding. The acceptance test is that of
    :func:`.shape.solve_shape`: residual rows within 1e-11, the others within 1e-11 of
    the shape's scale.
    """
    scale = np.max(np.abs(rows), axis=1)
    fixed = coef - np.linalg.lstsq(rows / scale[:, None], (rows @ coef - rhs) / scale,
                                   rcond=1e-15)[0]
    miss = np.abs(rows @ fixed - rhs)
    size = max(1.0, float(np.max(np.abs(rows[residual_count:]) @ np.abs(fixed))))
    if np.all(miss[:residual_count] <= 1e-11) and np.all(miss[residual_count:] <= 1e-11 * size):
        return fixed
    return None


def linear_program(cost, a_ub, b_ub, a_eq, b_eq, bounds, groups, per_group=1, guess=None,
        stop=np.inf):
    """Solve an LP with HiGHS by row generation; return x, or None if it fails.

    Each row is scaled to unit max norm. Of the rows of one group (the signs, and
    directions, of one node) only one or two are active, so the LP is first solved with
    the ``per_group`` rows (a count, or per row the count of its group) of least slack
    at ``guess`` from each group (the first ones without a guess), then again with the
    ``per_group`` most violated rows of each group added, until none is violated;
    ``groups`` None solves with every row at once. Each working set's LP is a
    relaxation, so the final solution is the whole LP's; and once a relaxation's optimum
    exceeds ``stop`` its solution is returned at once (its value is then a lower bound
    on the whole LP's). A failure (infeasible, or numerically troubled) returns None,
    which the callers take as infeasible.
    """
    # A zero row (G at s = 0) stays as the trivial 0 <= b.
    su = np.maximum(np.max(np.abs(a_ub), axis=1), np.finfo(float).tiny)
    se = np.max(np.abs(a_eq), axis=1)
    a_ub, b_ub, a_eq, b_eq = a_ub / su[:, None], b_ub / su, a_eq / se[:, None], b_eq / se

    def least_slack(rows, slack):
        """Return the ``per_group`` rows of least slack of each group among ``rows``."""
        order = rows[np.lexsort((slack[rows], groups[rows]))]
        first = np.flatnonzero(np.concatenate([[True], np.diff(groups[order]) != 0]))
        rank = np.arange(order.size) - np.repeat(first, np.diff(np.append(first, order.size)))
        return order[rank < np.broadcast_to(per_group, groups.shape)[order]]

    if groups is None:
        working = np.arange(b_ub.size)
    else:
        working = least_slack(np.arange(b_ub.size), np.zeros(b_ub.size) if guess is None
                              else b_ub - a_ub @ guess)
    while True:
        # Presolve only costs time here: the rows are dense and none is redundant.
        res = linprog(cost, A_ub=a_ub[working], b_ub=b_ub[working], A_eq=a_eq, b_eq=b_eq,
                      bounds=bounds, method='highs', options={'presolve': False})
        if res.status != 0:
            return None
        if res.fun > stop:
            return res.x
        slack = b_ub - a_ub @ res.x
        violated = np.setdiff1d(np.flatnonzero(slack < -ROW_SLACK), working)
        if violated.size == 0:
            return res.x
        working = np.union1d(working, least_slack(violated, slack))


def plus_minus(rows: np.ndarray) -> np.ndarray:
    """Return ``rows`` stacked over ``-rows``: ``|rows @ x| <= b`` as one-sided rows."""
    return np.vstack([rows, -rows])


def unit_rhs(rows: np.ndarray) -> np.ndarray:
    """Return the right-hand side of condition rows: zero but for the unit integral."""
    rhs = np.zeros(rows.shape[0])
    rhs[-1] = 1.0
    return rhs


def minimise_last(size: int):
    """Return the LP's cost and bounds: coefficients free, the last variable >= 0 minimised."""
    cost = np.zeros(size + 1)
    cost[-1] = 1.0
    return cost, [(None, None)] * size + [(0.0, None)]


@dataclass
class Exchange:
    """What the trials of one design pass on to the next command length.

    The maxima move little between nearby lengths, so the nodes that one trial added (in
    s for |g| and |G|, in frequency for each band) save the next its exchange rounds,
    and its LP solution picks the next one's first working rows. More nodes only tighten
    a relaxation, and the guess only the speed, so none of this changes a decision.
    """

    s_g: np.ndarray
    s_v: np.ndarray
    cuts: list = field(default_factory=list)
    guess: np.ndarray | None = None

    def s_rows(self, basis: Basis):
        """Return the rows ``|g| <= t`` and ``0 <= G <= 1``, their right-hand side and groups.

        The columns are the coefficients and t, the LP's bound on the peak |g|. The two
        rows of a node form a group (see :func:`linear_program`).
        """
        vg, vv = basis.vander(self.s_g), basis.vander(self.s_v, -1)
        # G(0) = 0 by definition: its row's rounding noise, scaled to unit norm by linear_program,
        # would be an arbitrary O(1) row against the bound G >= 0.
        vv[self.s_v == 0.0] = 0.0
        rows = np.vstack([np.hstack([plus_minus(vg), -np.ones((2 * self.s_g.size, 1))]),
                          np.hstack([plus_minus(vv), np.zeros((2 * self.s_v.size, 1))])])
        # G <= 1 and -G <= 0: the decelerate segment's velocity is U (1 - G).
        rhs = np.concatenate([np.zeros(2 * self.s_g.size), np.ones(self.s_v.size),
                              np.zeros(self.s_v.size)])
        groups = np.concatenate([np.tile(np.arange(self.s_g.size), 2),
                                 np.tile(self.s_g.size + np.arange(self.s_v.size), 2)])
        return rows, rhs, groups

    def rows(self) -> int:
        """Return the number of rows of :meth:`s_rows`."""
        return 2 * (self.s_g.size + self.s_v.size)

    def check_s(self, basis: Basis, coef: np.ndarray, g_level: float):
        """Return the continuous peak |g| and speed ratio, adding nodes where they exceed.

        The speed ratio is ``max(max G, 1 - min G)`` (:func:`..design.speed_ratio`), the
        largest |v| / U of the accelerate and decelerate segments. Nodes go where |g|
        exceeds ``g_level`` and where G leaves [0, 1] by more than :data:`VELOCITY_SLACK`.
        """
        at_g, g = shape_maxima(basis, coef)
        at_high, high = shape_maxima(basis, coef, -1, 1)
        at_low, low = shape_maxima(basis, coef, -1, -1)   # -G: its maxima are G's minima
        self.s_g = np.union1d(self.s_g, at_g[g > g_level])
        self.s_v = np.union1d(self.s_v, np.concatenate([at_high[high > 1.0 + VELOCITY_SLACK],
                                                        at_low[low > VELOCITY_SLACK]]))
        return float(np.max(g)), max(float(np.max(high)), 1.0 + float(np.max(low)))


def check_limits(max_velocity: float, max_acceleration: float) -> None:
    """Raise DesignError unless both limits are finite and > 0."""
    for name, value in (('max_velocity', max_velocity), ('max_acceleration', max_acceleration)):
        if not (math.isfinite(value) and value > 0.0):
            raise DesignError(f'{name} must be finite and > 0, got {value!r}')


def condition_count(modes: Modes, derivative_modes: Modes | None) -> int:
    """Return the residual rows of the square design: two per mode and derivative mode."""
    return 2 * (len(modes) + (len(derivative_modes) if derivative_modes else 0))
