"""Shaped commands with excess terms, chosen by linear programming.

The square PIC and WIC designs (:func:`..design.design_shaped`) have as many basis terms
as conditions, so the command length tau alone fixes the shape. With ``excess`` more
terms the conditions leave a family of shapes, and a linear program picks one:

* :func:`minimum_time`: every condition of the square design holds exactly; among those
  shapes the LP finds the least peak |g| (a minimax problem), and tau is the shortest
  whose best shape keeps ``|f| = (U / tau) |g| <= max_acceleration``.
* :func:`robust`: no exact zeros; the residual of every mode stays within
  ``residual_tolerance`` anywhere in its frequency band (the robust design of the review,
  Sec. 3.3, over the Chebyshev grid of its Eq. 18, but minimax by LP where its Eq. 19-21
  average by QP), and tau is the shortest for which some shape does so within the limits.

Both are semi-infinite: a bound at every s in [0, 1] and at every frequency of a band.
An LP over finitely many nodes relaxes it; the continuous maxima of its solution are then
located on a dense grid and refined, and nodes are added where a bound is exceeded (an
exchange method) until the continuous check passes. A design is returned only after
that check, so no grid decides a claim.

The shape's velocity ``G(s)`` (the integral of g) is kept within [0, 1] as well: the
accelerate segment's velocity is ``U G`` and the decelerate one's ``U (1 - G)``, so both
stay within U, the cruise velocity, which is ``max_velocity`` (an overshoot of up to
:data:`VELOCITY_SLACK` that the LP leaves lowers U by as much, as
:func:`..design.design_shaped` does; see :func:`..design.speed_ratio`). ``|G| <= 1``
alone would let the decelerate segment reach ``U (1 - min G)``, up to 2 U.

Each LP is well scaled (orthogonal bases, every row scaled to unit max norm) and solved
by HiGHS (:func:`scipy.optimize.linprog`) over a working set of its rows (:func:`_lp`).
Everything is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.optimize import linprog

from ..design import (
    FAMILIES,
    MAX_COMMAND_LENGTH,
    TAU_RTOL,
    DesignError,
    ShapedDesign,
    check_command_cap,
    scan_shortest,
)
from ..modes import Modes
from .shape import Basis, Shape, boundary_rows, condition_rows, residual_rows

#: Default excess terms of :func:`minimum_time` per method. tau falls steeply with the
#: first few terms and slowly after (quintuple pendulum, tau [s] for excess 0/4/8/16/32:
#: PIC 1.093/1.050/1.043/1.030/1.020, WIC 1.114/1.103/1.090/1.066/1.048), while the
#: design time grows with the basis (about 0.5 s at 8, 2.5 s at 32); the WIC gains per
#: term about half what the PIC does.
MINIMUM_TIME_EXCESS = {'pic': 8, 'wic': 16}
#: Default excess terms of :func:`robust` (quintuple pendulum, +-10 % at 5 %, tau [s] for
#: excess 8/16/24: PIC 1.741/1.663/1.653, WIC 1.842/1.710/1.688; at 8 the residual alone
#: limits, the design time doubles from 16 to 24).
ROBUST_EXCESS = 16
#: Relative resolution of the robust command length.
ROBUST_TAU_RTOL = 1e-4
#: Directions K of the polygon that stands for the residual's circle (see
#: :func:`polygon_directions`): conservative by at most 1 - cos(pi / 2K) = 0.48 %.
DIRECTIONS = 16
#: Directions and s nodes per term of the screening LP of :func:`_most_robust`.
SCREEN_DIRECTIONS = 4
SCREEN_S_PER_TERM = 2
#: Chebyshev nodes of a band for the LP: BAND_NODES_MIN plus BAND_NODES_PER_RAD per
#: radian of the residual's phase across it (see :meth:`_Band.count`).
BAND_NODES_MIN = 4
BAND_NODES_PER_RAD = 1.0
#: The band verification grid is this many times denser than the LP's band nodes.
VERIFY_DENSITY = 20
#: With ``damping_tolerance``, the LP holds each mode's band at ZETA_LINES damping ratios
#: evenly across [zeta - dz, zeta + dz] (clipped to [0, ZETA_MAX]), and every design is
#: verified at ZETA_VERIFY_LINES of them (the LP's among them); a verification line that
#: exceeds the tolerance joins the LP's. The residual varies smoothly with zeta: the
#: kernel gains the factor ``exp(-omega tau dz (1 - s))``, which does not oscillate in s.
ZETA_LINES = 3
ZETA_VERIFY_LINES = 13
ZETA_MAX = 0.99
#: Longest command length that :func:`robust` searches (below max_command_length):
#: ROBUST_CAP times the longer of U / a_max and the period of the lowest band frequency,
#: but at most BAND_PHASE_MAX
#: radians of the residual's phase across the widest band (what the grids resolve).
ROBUST_CAP = 10.0
BAND_PHASE_MAX = 400.0
#: LP nodes in s per basis term for |g| and for |G|, before any exchange. G is smoother.
S_NODES_PER_TERM = 8
V_NODES_PER_TERM = 2
#: Grid in s per basis term on which the continuous maxima are first located.
S_CHECK_PER_TERM = 32
#: Zoom refinement of a located maximum: each pass narrows its bracket 4-fold, so seven
#: leave 6e-5 of the grid spacing, and the value is then exact to about 1e-10 relative
#: (its error is quadratic in that of the location). Only the maxima within ZOOM_RANGE
#: times the function's size of the highest are refined: the grids (32 points per term,
#: 20 per band node) are fine enough that none of the others can be the highest (a grid
#: point misses its maximum by at most max|y''| h^2 / 8, about 0.3 % of max|y| for the
#: polynomials and harmonics of these bases by Bernstein's inequality), and the others
#: serve only as nodes.
ZOOM_POINTS = 9
ZOOM_PASSES = 7
ZOOM_RANGE = 0.02
#: Exchange rounds before a command length is given up as infeasible.
MAX_ROUNDS = 12
#: Rows per node that the row generation of :func:`_lp` starts with and adds at once in
#: :func:`robust`: three of the polygon's directions pin the residual's phase and size.
POLYGON_ROWS = 3
#: Violation of a scaled LP row above which it joins the working set.
ROW_SLACK = 1e-9
#: Relative margin below max_acceleration that the LP of :func:`robust` aims at, so that
#: the continuous peak is rarely above the limit when the nodes are not.
ACCELERATION_MARGIN = 1e-4
#: Weight of the peak |g| against the residual in the robust LP, in units of
#: residual_tolerance / limit: it costs the residual at most this fraction of the
#: tolerance (see :func:`_most_robust`).
TIE_BREAK = 1e-3
#: Velocity overshoot [fraction of U] above which nodes are added for 0 <= G <= 1, and up to
#: which U is lowered instead: above HiGHS's feasibility tolerance (1e-7 on the scaled
#: rows), which a node's row may be off by.
VELOCITY_SLACK = 2e-7
#: Frequencies per call when a band is evaluated (bounds the memory of the kernels).
BAND_CHUNK = 2048


def enlarged_basis(method: str, conditions: int, excess: int) -> Basis:
    """Return the PIC or WIC basis for ``conditions`` residual rows plus ``excess`` terms.

    Parameters
    ----------
    method : str
        ``pic`` or ``wic``.
    conditions : int
        Residual rows of the square design (real and imaginary parts counted apiece).
    excess : int
        Terms beyond the square design, >= 0; for the WIC even (a harmonic per two).

    Raises
    ------
    DesignError
        For an unknown method or an invalid ``excess``.

    """
    if method not in FAMILIES:
        raise DesignError(f'method must be one of {sorted(FAMILIES)}, got {method!r}')
    if excess < 0 or (method == 'wic' and excess % 2):
        raise DesignError(f'excess must be >= 0 (and even for the wic), got {excess}')
    # Each family's square rule, asked for more conditions, gives exactly the extra terms.
    return FAMILIES[method](conditions + excess)


def _s_nodes(basis: Basis, per_term: int) -> np.ndarray:
    """Return ``per_term`` Chebyshev-Lobatto nodes per basis term on [0, 1].

    They crowd toward the ends, where polynomials oscillate fastest and where G must
    leave 0 and reach 1 without overshoot: with g and g' zero at both ends, ``G`` goes as
    ``s^3`` and ``G - 1`` as ``(1 - s)^3`` there, so between the last node and an end it
    can hardly leave [0, 1].
    """
    n = per_term * basis.size
    return 0.5 - 0.5 * np.cos(np.pi * np.arange(n + 1) / n)


def chebyshev_nodes(lo: float, hi: float, count: int) -> np.ndarray:
    """Return ``count`` Chebyshev-Lobatto nodes of [lo, hi], ascending (review Eq. 18)."""
    if count == 1 or hi == lo:
        return np.array([0.5 * (lo + hi)])
    k = np.arange(count)
    return 0.5 * (hi + lo) - 0.5 * (hi - lo) * np.cos(np.pi * k / (count - 1))


def _local_maxima(value, grid: np.ndarray, y: np.ndarray):
    """Return the locations and values of the local maxima of ``value`` over ``grid``.

    ``y`` is ``value(grid)``. A grid point counts when it is not below its neighbours
    (the ends have one; the last point of a flat top counts). Those within
    :data:`ZOOM_RANGE` times the largest ``|y|`` of the highest are refined (an absolute
    margin, since the grid's miss scales with the function's size, so that it also
    serves values of either sign) by zooming: the bracket between the
    neighbours is resampled at :data:`ZOOM_POINTS` points and narrowed to the neighbours
    of the best one (within the grid's span), :data:`ZOOM_PASSES` times, all maxima in
    one call per pass.
    """
    n = grid.size
    if n < 3:
        k = int(np.argmax(y))
        return grid[k:k + 1], y[k:k + 1]
    interior = np.flatnonzero((y[1:-1] >= y[:-2]) & (y[1:-1] > y[2:])) + 1
    ends = [i for i in (0, n - 1) if y[i] >= y[1 if i == 0 else n - 2]]
    k = np.concatenate([interior, np.array(ends, dtype=int)])
    x, yx = grid[k], y[k]
    top = np.flatnonzero(yx >= np.max(yx) - ZOOM_RANGE * np.max(np.abs(y)))
    lo, hi = grid[np.maximum(k[top] - 1, 0)], grid[np.minimum(k[top] + 1, n - 1)]
    steps = np.linspace(0.0, 1.0, ZOOM_POINTS)
    rows = np.arange(top.size)
    for _ in range(ZOOM_PASSES):
        pts = np.clip(lo[:, None] + (hi - lo)[:, None] * steps, grid[0], grid[-1])
        vals = value(pts.ravel()).reshape(pts.shape)
        j = np.argmax(vals, axis=1)
        better = vals[rows, j] >= yx[top]
        x[top] = np.where(better, pts[rows, j], x[top])
        yx[top] = np.where(better, vals[rows, j], yx[top])
        width = (hi - lo) / (ZOOM_POINTS - 1)
        lo, hi = x[top] - width, x[top] + width
    return x, yx


def shape_maxima(basis: Basis, coef: np.ndarray, order: int = 0, sign: int = 0):
    """Return the locations in s and the values of the local maxima of |g| (or |G|).

    Parameters
    ----------
    basis : Basis
    coef : numpy.ndarray
        Shape coefficients.
    order : int
        0 for g, -1 for its integral G, 1 and 2 for its derivatives.
    sign : int
        0 for the maxima of the absolute value, 1 for those of the value, -1 for those of
        its negative (the minima, negated).

    Returns
    -------
    tuple of numpy.ndarray
        Located on :data:`S_CHECK_PER_TERM` nodes per term and refined by zooming; the
        value of the highest is exact to about 1e-10 relative.

    """
    def value(s):
        y = basis.vander(s, order) @ coef
        return np.abs(y) if sign == 0 else sign * y

    grid, rows = _check_grid(basis, order)
    y = rows @ coef
    return _local_maxima(value, grid, np.abs(y) if sign == 0 else sign * y)


@lru_cache(maxsize=16)
def _check_grid(basis: Basis, order: int):
    """Return the grid of :func:`shape_maxima` and the basis there: fixed per basis."""
    grid = _s_nodes(basis, S_CHECK_PER_TERM)
    rows = basis.vander(grid, order)
    rows.setflags(write=False)
    return grid, rows


def amplitude_map(zeta: float) -> np.ndarray:
    """Return M with ``||M [Re Z, Im Z]|| = normalised_amplitude(Z, zeta)``.

    From :func:`.shape.normalised_amplitude`: over U / omega, ``q' / omega = Re Z -
    zeta r Im Z`` and ``q = r Im Z`` with ``r = 1 / sqrt(1 - zeta^2)``.
    """
    r = 1.0 / math.sqrt(1.0 - zeta ** 2)
    return np.array([[1.0, -zeta * r], [0.0, r]])


def _band_rows(basis: Basis, omega: np.ndarray, zeta: float, tau: float) -> np.ndarray:
    """Return the real rows (len(omega), 2, size) of ``M [Re Z, Im Z] / U`` at ``omega``.

    ``omega`` may repeat or nearly repeat (zoom brackets share ends, clipping piles points
    on the band edges), which :class:`Modes` rejects: each distinct frequency is evaluated
    once, and those within 2e-9 of their predecessor in a further call.
    """
    unique, back = np.unique(omega, return_inverse=True)
    close = np.concatenate([[False], np.diff(unique) <= 2e-9 * unique[1:]])
    z = np.zeros((unique.size, basis.size), dtype=complex)
    apart = unique[~close]
    z[~close] = np.vstack([residual_rows(basis, Modes(apart[i:i + BAND_CHUNK], zeta), tau)
                           for i in range(0, apart.size, BAND_CHUNK)])
    x = np.einsum('ij,kjn->kin', amplitude_map(zeta), np.stack([z.real, z.imag], axis=1))
    if close.any():
        x[close] = _band_rows(basis, unique[close], zeta, tau)
    return x[back.ravel()]


def band_maxima(shape: Shape, tau: float, lo: float, hi: float, zeta: float,
                count: int):
    """Return the frequencies [rad/s] and values of the local residual maxima in a band.

    Parameters
    ----------
    shape : Shape
    tau : float
        Command length [s].
    lo, hi : float
        Band edges [rad/s].
    zeta : float
        Damping ratio of the mode [-].
    count : int
        Points of the uniform grid on which the maxima are first located; each is then
        refined by zooming (:func:`_local_maxima`).

    Returns
    -------
    tuple of numpy.ndarray
        Frequencies and residuals over U / omega (:func:`.shape.normalised_amplitude`).

    """
    def value(w):
        rows = _band_rows(shape.basis, w, zeta, tau)
        return np.linalg.norm(rows @ shape.coefficients, axis=1)

    grid, rows = _band_grid(shape.basis, lo, hi, zeta, tau, count)
    return _local_maxima(value, grid, np.linalg.norm(rows @ shape.coefficients, axis=1))


@lru_cache(maxsize=16)
def _band_grid(basis: Basis, lo: float, hi: float, zeta: float, tau: float, count: int):
    """Return the grid of :func:`band_maxima` and its rows: the same in every round."""
    grid = np.linspace(lo, hi, count) if hi > lo else np.array([lo])
    rows = _band_rows(basis, grid, zeta, tau)
    rows.setflags(write=False)
    return grid, rows


def _polish(rows: np.ndarray, rhs: np.ndarray, coef: np.ndarray,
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


def _lp(cost, a_ub, b_ub, a_eq, b_eq, bounds, groups, per_group=1, guess=None,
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


def _pm(rows: np.ndarray) -> np.ndarray:
    """Return ``rows`` stacked over ``-rows``: ``|rows @ x| <= b`` as one-sided rows."""
    return np.vstack([rows, -rows])


def _unit_rhs(rows: np.ndarray) -> np.ndarray:
    """Return the right-hand side of condition rows: zero but for the unit integral."""
    rhs = np.zeros(rows.shape[0])
    rhs[-1] = 1.0
    return rhs


def _minimise_last(size: int):
    """Return the LP's cost and bounds: coefficients free, the last variable >= 0 minimised."""
    cost = np.zeros(size + 1)
    cost[-1] = 1.0
    return cost, [(None, None)] * size + [(0.0, None)]


@dataclass
class _Exchange:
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
        rows of a node form a group (see :func:`_lp`).
        """
        vg, vv = basis.vander(self.s_g), basis.vander(self.s_v, -1)
        # G(0) = 0 by definition: its row's rounding noise, scaled to unit norm by _lp,
        # would be an arbitrary O(1) row against the bound G >= 0.
        vv[self.s_v == 0.0] = 0.0
        rows = np.vstack([np.hstack([_pm(vg), -np.ones((2 * self.s_g.size, 1))]),
                          np.hstack([_pm(vv), np.zeros((2 * self.s_v.size, 1))])])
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


def _least_peak(basis: Basis, rows: np.ndarray, residual_count: int, limit: float,
                state: _Exchange):
    """Return (coefficients, speed ratio) meeting ``rows`` with peak |g| within ``limit``.

    The LP minimises t subject to ``|g| <= t`` and ``0 <= G <= 1`` at the nodes and the
    equality ``rows``. Rounds stop once the decision is clear: when an LP's t (a lower
    bound on the least peak, its nodes being a subset of [0, 1]) exceeds ``limit``, or
    when the continuous peaks are within the limits (|g| within ``limit`` times the
    velocity overshoot that lowers U). Returns None for the coefficients when no shape
    was found within ``limit``.
    """
    cost, bounds = _minimise_last(basis.size)
    rhs = _unit_rhs(rows)
    a_eq = np.hstack([rows, np.zeros((rows.shape[0], 1))])
    for _ in range(MAX_ROUNDS):
        a_ub, b_ub, groups = state.s_rows(basis)
        x = _lp(cost, a_ub, b_ub, a_eq, rhs, bounds, groups, guess=state.guess, stop=limit)
        if x is None or x[-1] > limit:
            return None, np.inf
        state.guess = x
        coef = _polish(rows, rhs, x[:-1], residual_count)
        if coef is None:
            return None, np.inf
        peak_g, peak_v = state.check_s(basis, coef, x[-1] * (1.0 + 1e-12))
        if peak_v <= 1.0 + VELOCITY_SLACK and peak_g <= limit * max(1.0, peak_v):
            return coef, peak_v
    return None, np.inf


def _check_limits(max_velocity: float, max_acceleration: float) -> None:
    """Raise DesignError unless both limits are finite and > 0."""
    for name, value in (('max_velocity', max_velocity), ('max_acceleration', max_acceleration)):
        if not (math.isfinite(value) and value > 0.0):
            raise DesignError(f'{name} must be finite and > 0, got {value!r}')


def _conditions(modes: Modes, derivative_modes: Modes | None) -> int:
    """Return the residual rows of the square design: two per mode and derivative mode."""
    return 2 * (len(modes) + (len(derivative_modes) if derivative_modes else 0))


def minimum_time(method: str, modes: Modes, max_velocity: float, max_acceleration: float,
                 derivative_modes: Modes | None = None,
                 excess: int | None = None,
                 max_command_length: float = MAX_COMMAND_LENGTH) -> ShapedDesign:
    """Design the shortest PIC or WIC accelerate segment that cancels ``modes`` exactly.

    The shape meets every condition of :func:`..design.design_shaped` (zero residual of
    each mode, zero derivative for ``derivative_modes``, f and f' zero at both ends, unit
    integral) in a basis with ``excess`` more terms; of all such shapes the LP finds one
    of least peak |g| at each tau, and tau is the shortest at which that peak keeps |f|
    within ``max_acceleration``. ``0 <= G <= 1`` is imposed too, so that U =
    ``max_velocity`` holds in the accelerate and the decelerate segment.

    Parameters
    ----------
    method : str
        ``pic`` or ``wic``.
    modes : Modes
        Modes to cancel (virtual frequencies included).
    max_velocity, max_acceleration : float
        Limits [m/s], [m/s^2], > 0.
    derivative_modes : Modes, optional
        Modes that also get the zero-derivative constraints (Eq. 18).
    excess : int, optional
        Basis terms beyond the square design, >= 0 (even for the WIC); by default
        :data:`MINIMUM_TIME_EXCESS` of the method. 0 gives the square design.
    max_command_length : float
        Longest tau tried [s].

    Returns
    -------
    ShapedDesign
        The conditions hold to rounding (1e-11 on Z / U, as :func:`.shape.solve_shape`);
        the continuous peak |f| (not only at the LP's nodes) is within
        ``max_acceleration``; ``velocity`` is ``max_velocity``, lowered only by a
        velocity overshoot below :data:`VELOCITY_SLACK`; tau is within :data:`..design.TAU_RTOL`
        (relative) of the shortest such length on the scan of
        :func:`..design.scan_shortest`.

    Raises
    ------
    DesignError
        For invalid arguments, or when no command length up to ``max_command_length``
        meets the conditions.

    """
    _check_limits(max_velocity, max_acceleration)
    conditions = _conditions(modes, derivative_modes)
    excess = MINIMUM_TIME_EXCESS.get(method, 0) if excess is None else excess
    basis = enlarged_basis(method, conditions, excess)
    state = _Exchange(_s_nodes(basis, S_NODES_PER_TERM), _s_nodes(basis, V_NODES_PER_TERM))

    def trial(tau):
        rows = condition_rows(basis, modes, tau, derivative_modes)
        coef, peak_v = _least_peak(basis, rows, conditions,
                                   max_acceleration * tau / max_velocity, state)
        return None if coef is None else (coef, peak_v)

    rigid = max_velocity / max_acceleration
    check_command_cap(max_command_length, rigid)
    found = scan_shortest(trial, rigid, max_command_length, TAU_RTOL)
    if found is None:
        raise DesignError(f'no command length up to max_command_length '
                          f'{max_command_length:g} s lets a {method} with {excess} excess '
                          'terms cancel these modes within max_acceleration '
                          f'{max_acceleration:g} m/s^2 and max_velocity: raise '
                          'max_command_length or max_acceleration, lower max_velocity, or '
                          'leave out the lowest modes')
    tau, (coef, peak_v) = found
    return ShapedDesign(method, Shape(basis, coef), tau, max_velocity / max(1.0, peak_v), modes)


def polygon_directions(count: int | None = None) -> np.ndarray:
    """Return the (count, 2) unit vectors u_k at angles pi k / count, k = 0 .. count - 1.

    ``|<u_k, x>| <= h`` for all k is a regular polygon of 2 count sides and inradius h,
    whose corners lie at ``h / cos(pi / (2 count))``. So ``|<u_k, x>| <= r cos(pi /
    (2 count))`` implies ``||x|| <= r``: an inner approximation of the circle, conservative
    by at most ``1 - cos(pi / (2 count))`` (0.48 % for 16). And ``||x|| <= r`` implies
    ``|<u_k, x>| <= r``: an outer one. ``count`` defaults to :data:`DIRECTIONS`.
    """
    count = count or DIRECTIONS
    angle = np.pi * np.arange(count) / count
    return np.column_stack([np.cos(angle), np.sin(angle)])


@dataclass(frozen=True)
class _Band:
    """The frequency band [lo, hi] [rad/s] of one mode of damping ratio ``zeta``."""

    lo: float
    hi: float
    zeta: float

    def count(self, tau: float) -> int:
        """Return the LP's Chebyshev nodes in the band for command length ``tau`` [s].

        Across the band the residual's phase turns by about ``(hi - lo) tau`` (its kernel
        is ``exp(i omega t)`` for t up to tau); a node per radian, plus a few, resolves
        it, and the exchange adds nodes where that was not enough.
        """
        if self.hi == self.lo:
            return 1
        return BAND_NODES_MIN + math.ceil(BAND_NODES_PER_RAD * (self.hi - self.lo) * tau)


def _robust_rows(basis: Basis, tau: float, bands: list[_Band], nodes: list[np.ndarray],
                 directions: np.ndarray, weight: float, s_rows):
    """Return the inequality rows of the robust LP, their right-hand side and groups.

    The variables are the coefficients, t and r. ``|<u_k, M Z(omega) / U>| <= weight r``
    for the ``directions`` u_k at the band ``nodes`` (one group per node), then
    ``s_rows`` = (rows, rhs, groups) of :meth:`_Exchange.s_rows` in the coefficients and
    t.
    """
    n = basis.size
    polygon = np.vstack([np.einsum('kj,mjn->mkn', directions,
                                   _band_rows(basis, w, b.zeta, tau)).reshape(-1, n)
                         for b, w in zip(bands, nodes, strict=True)])
    count = sum(w.size for w in nodes)
    rows, rhs, groups = s_rows
    return (np.vstack([np.hstack([_pm(polygon), np.zeros((2 * len(polygon), 1)),
                                  np.full((2 * len(polygon), 1), -weight)]),
                       np.hstack([rows, np.zeros((len(rows), 1))])]),
            np.concatenate([np.zeros(2 * len(polygon)), rhs]),
            np.concatenate([np.tile(np.repeat(np.arange(count), len(directions)), 2),
                            count + groups]))


def _most_robust(basis: Basis, eq_rows: np.ndarray, eq_count: int, tau: float,
                 bands: list[_Band], limit: float, tolerance: float, state: _Exchange,
                 checks: list[_Band] = ()):
    """Return (coefficients, worst residual, speed ratio) of a shape within the spec at tau.

    A small relaxation screens first: :data:`SCREEN_DIRECTIONS` directions with unit
    weight at a quarter of the band nodes, and |g| <= ``limit`` at
    :data:`SCREEN_S_PER_TERM` s nodes per term. Its least r bounds the worst residual of
    any shape from below, and most lengths that are too short fail it in one cheap solve.

    Then the LP minimises ``r + eps t`` subject to ``|<u_k, M Z / U>| <= r cos(pi / 2K)``
    at the band nodes (the polygon of :func:`polygon_directions`, which implies a
    residual within r there), ``|g| <= t <= limit (1 - margin)`` and ``0 <= G <= 1`` at the
    s nodes, and the equalities ``eq_rows``. ``eps t`` (:data:`TIE_BREAK`) costs r at
    most 1e-3 of the tolerance and picks, of the shapes of least r, a gentle one: a
    vertex with |g| at the limit only where r needs it, whose continuous peak the
    nodes then hold. Each round verifies its solution: the residual maxima on grids
    :data:`VERIFY_DENSITY` times denser than the band nodes, refined
    (:func:`band_maxima`), and the continuous extrema of g and G; where the spec is
    exceeded, those maxima become nodes. ``checks`` are further bands (damping lines
    between those of ``bands``) that are verified in the same way; one that exceeds the
    tolerance moves from ``checks`` to ``bands`` (with its maxima as nodes), for this and
    every later trial: like the nodes, it only tightens the relaxation.

    Returns None for the coefficients, with a lower bound on the worst residual that any
    shape leaves at this tau (``inf`` when the limits leave no shape), once an LP's r
    exceeds the tolerance (for the polygon: the spec is then out of reach with its
    margin), or after :data:`MAX_ROUNDS` rounds.
    """
    n = basis.size
    rhs = _unit_rhs(eq_rows)
    a_eq = np.hstack([eq_rows, np.zeros((eq_rows.shape[0], 2))])
    s_screen = _s_nodes(basis, SCREEN_S_PER_TERM)
    a_ub, b_ub, _ = _robust_rows(
        basis, tau, bands,
        [chebyshev_nodes(b.lo, b.hi, -(-b.count(tau) // 4) + 1) for b in bands],
        polygon_directions(SCREEN_DIRECTIONS), 1.0,
        _Exchange(s_screen, np.zeros(0)).s_rows(basis))
    cost = np.zeros(n + 2)
    cost[-1] = 1.0
    free = [(None, None)] * n
    # Any shape within rho of every band frequency meets these rows with r = rho.
    x = _lp(cost, a_ub, b_ub, a_eq, rhs, free + [(0.0, limit), (0.0, None)], None)
    if x is None or x[-1] > tolerance:
        return None, np.inf if x is None else x[-1], np.inf
    bound = x[-1]
    shrink = math.cos(math.pi / (2 * DIRECTIONS))
    g_level = limit * (1.0 - ACCELERATION_MARGIN)
    cost[-2] = TIE_BREAK * tolerance / limit
    for _ in range(MAX_ROUNDS):
        nodes = [np.union1d(chebyshev_nodes(b.lo, b.hi, b.count(tau)), cut)
                 for b, cut in zip(bands, state.cuts, strict=True)]
        a_ub, b_ub, groups = _robust_rows(basis, tau, bands, nodes, polygon_directions(),
                                          shrink, state.s_rows(basis))
        # Three rows of each band node, one of each s node (only one sign can be active).
        per_group = np.where(np.arange(b_ub.size) < b_ub.size - state.rows(), POLYGON_ROWS, 1)
        # The last full solution (at a nearby tau, at first the screen's) picks the rows.
        # Every shape of r = rho has an objective below rho + eps g_level: past that
        # the LP may stop early.
        x = _lp(cost, a_ub, b_ub, a_eq, rhs, free + [(0.0, g_level), (0.0, None)], groups,
                per_group, x if state.guess is None else state.guess,
                stop=tolerance + cost[-2] * g_level)
        if x is None:
            return None, np.inf, np.inf
        state.guess = x
        # Any shape within rho of every band frequency meets the polygon with
        # r = rho / shrink and any t: so this is a lower bound too.
        bound = max(bound, shrink * (x[-1] + cost[-2] * (x[-2] - g_level)))
        if x[-1] > tolerance:
            return None, bound, np.inf
        coef = _polish(eq_rows, rhs, x[:n], eq_count)
        if coef is None:
            return None, bound, np.inf
        shape = Shape(basis, coef)
        found = [band_maxima(shape, tau, b.lo, b.hi, b.zeta, VERIFY_DENSITY * b.count(tau))
                 for b in bands]
        state.cuts = [np.union1d(cut, w[value > tolerance])
                      for cut, (w, value) in zip(state.cuts, found, strict=True)]
        worst = max(float(np.max(value)) for _, value in found)
        for b in list(checks):
            w, value = band_maxima(shape, tau, b.lo, b.hi, b.zeta,
                                   VERIFY_DENSITY * b.count(tau))
            worst = max(worst, float(np.max(value)))
            if np.max(value) > tolerance:
                checks.remove(b)
                bands.append(b)
                state.cuts.append(w[value > tolerance])
        peak_g, peak_v = state.check_s(basis, coef, x[-2] * (1.0 + 1e-12))
        if (worst <= tolerance and peak_v <= 1.0 + VELOCITY_SLACK
                and peak_g <= limit * max(1.0, peak_v)):
            return coef, worst, peak_v
    return None, bound, np.inf


def robust(method: str, modes: Modes, max_velocity: float, max_acceleration: float,
           frequency_tolerance: float, residual_tolerance: float,
           derivative_modes: Modes | None = None, excess: int = ROBUST_EXCESS,
           max_command_length: float = MAX_COMMAND_LENGTH,
           damping_tolerance: float = 0.0) -> ShapedDesign:
    """Design the shortest PIC or WIC accelerate segment that meets a robustness spec.

    Every mode ``omega_i`` may lie anywhere in ``omega_i [1 - tol, 1 + tol]``
    (``tol = frequency_tolerance``, each mode independently), and its damping ratio
    anywhere in ``[zeta_i - dz, zeta_i + dz]`` clipped to [0, :data:`ZETA_MAX`] (``dz =
    damping_tolerance``); throughout that rectangle the residual
    (:func:`.shape.normalised_amplitude`: over U / omega, 1 for an unshaped velocity step)
    stays within ``residual_tolerance``. The segment keeps
    ``|f| <= max_acceleration``, ``0 <= G <= 1`` (U = ``max_velocity``), f and f' zero at
    both ends and the unit integral; ``derivative_modes`` get an exact zero residual and
    zero derivative (Eq. 17-18) on top.

    Parameters
    ----------
    method : str
        ``pic`` or ``wic``.
    modes : Modes
        Nominal modes.
    max_velocity, max_acceleration : float
        Limits [m/s], [m/s^2], > 0.
    frequency_tolerance : float
        Relative half-width of every band [-], 0 <= tol < 1.
    residual_tolerance : float
        Allowed residual over U / omega [-], 0 < value < 1.
    derivative_modes : Modes, optional
        Modes that also get the exact conditions of Eq. 17-18.
    excess : int
        Basis terms beyond the square design for ``modes``, >= 0 (even for the WIC).
    max_command_length : float
        Longest tau allowed [s]. The search stops earlier at :data:`ROBUST_CAP` times the
        longer of U / a_max and the period of the lowest band frequency, and at
        :data:`BAND_PHASE_MAX` radians over the widest band (what the grids resolve).
    damping_tolerance : float
        Absolute half-width of every damping band [-], 0 <= dz < 1; 0 for the nominal
        damping alone. It may be used with ``frequency_tolerance`` 0 (a damping band
        alone).

    Returns
    -------
    ShapedDesign
        ``modes`` are the nominal modes, which the segment leaves within the tolerance
        rather than at rest. Verified before it is returned: the largest residual in
        each band, located on a grid :data:`VERIFY_DENSITY` times denser than the LP's
        band nodes and refined to its local maximum (to about 1e-10 relative), is within
        ``residual_tolerance``, at :data:`ZETA_VERIFY_LINES` damping ratios across each
        damping band (not between them); the continuous peak |f| is within ``max_acceleration``;
        U is ``max_velocity`` but for a velocity overshoot below :data:`VELOCITY_SLACK`.
        tau is within
        :data:`ROBUST_TAU_RTOL` of the shortest verified length on the scan of
        :func:`_shortest`; the polygon's margin makes it slightly longer than with an
        exact circle.

    Raises
    ------
    DesignError
        For invalid arguments, or a spec that no command length up to
        the longest length searched meets; the message gives the least worst residual that the
        LP proves at the best length tried.

    """
    _check_limits(max_velocity, max_acceleration)
    if not 0.0 <= frequency_tolerance < 1.0:
        raise DesignError('frequency_tolerance must satisfy 0 <= value < 1, '
                          f'got {frequency_tolerance!r}')
    if not 0.0 < residual_tolerance < 1.0:
        raise DesignError('residual_tolerance must satisfy 0 < value < 1, '
                          f'got {residual_tolerance!r}')
    if not 0.0 <= damping_tolerance < 1.0:
        raise DesignError('damping_tolerance must satisfy 0 <= value < 1, '
                          f'got {damping_tolerance!r}')
    basis = enlarged_basis(method, _conditions(modes, derivative_modes), excess)

    def lines(count):
        """Return the bands of every mode at ``count`` damping ratios across its band."""
        out = []
        for w, z in zip(modes.omega, modes.zeta, strict=True):
            zetas = np.unique(np.clip(np.linspace(z - damping_tolerance, z + damping_tolerance,
                                                  count if damping_tolerance else 1),
                                      0.0, max(z, ZETA_MAX)))
            out += [_Band(w * (1.0 - frequency_tolerance), w * (1.0 + frequency_tolerance),
                          float(zk)) for zk in zetas]
        return out

    bands = lines(ZETA_LINES)
    checks = [b for b in lines(ZETA_VERIFY_LINES)
              if not any(b.lo == c.lo and abs(b.zeta - c.zeta) <= 1e-12 for c in bands)]
    rigid = max_velocity / max_acceleration
    check_command_cap(max_command_length, rigid)
    search = min(ROBUST_CAP * max(rigid, 2.0 * np.pi / bands[0].lo),
                 BAND_PHASE_MAX / max(max(b.hi - b.lo for b in bands), 1e-300))
    cap = min(max_command_length, search)
    state = _Exchange(_s_nodes(basis, S_NODES_PER_TERM), _s_nodes(basis, V_NODES_PER_TERM),
                      [np.zeros(0) for _ in bands])
    least = {'bound': np.inf, 'tau': cap}

    def trial(tau):
        if derivative_modes:
            eq_rows = condition_rows(basis, derivative_modes, tau, derivative_modes)
            eq_count = 4 * len(derivative_modes)
        else:
            eq_rows, eq_count = boundary_rows(basis), 0
        coef, worst, peak_v = _most_robust(basis, eq_rows, eq_count, tau, bands,
                                           max_acceleration * tau / max_velocity,
                                           residual_tolerance, state, checks)
        if coef is None:
            if worst < least['bound']:
                least.update(bound=worst, tau=tau)
            return None
        return coef, peak_v

    found = None if cap <= rigid else scan_shortest(trial, rigid, cap, ROBUST_TAU_RTOL)
    if found is None:
        # A longer max_command_length is a way out only where it, not the search, stopped.
        longer = ', a longer max_command_length' if max_command_length < search else ''
        damping = (f' and +-{damping_tolerance:g} of its damping ratio'
                   if damping_tolerance else '')
        smaller_dz = ' or damping_tolerance' if damping_tolerance else ''
        raise DesignError(
            f'no command length up to {cap:.3g} s keeps the residual of every mode within '
            f'residual_tolerance {residual_tolerance:g} over +-{frequency_tolerance:g} of '
            f'its frequency{damping}: the best length tried ({least["tau"]:.3g} s) leaves at '
            f'least {least["bound"]:.3g}. It needs residual_tolerance above that, a smaller '
            f'frequency_tolerance{smaller_dz}{longer} or more excess terms')
    tau, (coef, peak_v) = found
    return ShapedDesign(method, Shape(basis, coef), tau, max_velocity / max(1.0, peak_v), modes)
