"""Continuous maxima of a function on a grid: every local maximum, refined by zooming.

One mechanism for every claim about a shape's peak (:meth:`.shape.Shape.peak`, the LP
designs' verification of |g|, G and the residual over a band): the grid brackets each
local maximum, and those that could be the highest are refined, so a maximum between two
grid points is found even where a grid point at an end is higher.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def s_nodes(basis, per_term: int) -> np.ndarray:
    """Return ``per_term`` Chebyshev-Lobatto nodes per basis term on [0, 1].

    They crowd toward the ends, where polynomials oscillate fastest and where G must
    leave 0 and reach 1 without overshoot: with g and g' zero at both ends, ``G`` goes as
    ``s^3`` and ``G - 1`` as ``(1 - s)^3`` there, so between the last node and an end it
    can hardly leave [0, 1].
    """
    n = per_term * basis.size
    return 0.5 - 0.5 * np.cos(np.pi * np.arange(n + 1) / n)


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


def local_maxima(value, grid: np.ndarray, y: np.ndarray):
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


def shape_maxima(basis, coef: np.ndarray, order: int = 0, sign: int = 0):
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

    grid, rows = check_grid(basis, order)
    y = rows @ coef
    return local_maxima(value, grid, np.abs(y) if sign == 0 else sign * y)


@lru_cache(maxsize=16)
def check_grid(basis, order: int):
    """Return the grid of :func:`shape_maxima` and the basis there: fixed per basis."""
    grid = s_nodes(basis, S_CHECK_PER_TERM)
    rows = basis.vander(grid, order)
    rows.setflags(write=False)
    return grid, rows
