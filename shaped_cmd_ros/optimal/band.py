"""The shortest command that holds a residual tolerance over a band of each mode.

No exact zeros: the residual of every mode stays within ``residual_tolerance`` anywhere in
its frequency band (and damping band), the robust design of the review (Sec. 3.3, over
the Chebyshev grid of its Eq. 18), but minimax by LP where its Eq. 19-21 average by QP;
tau is the shortest for which some shape does so within the limits. The residual's circle
is bounded by a polygon inside it, verified on grids denser than the LP's nodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..commands.maxima import local_maxima, s_nodes
from ..commands.shape import Basis, Family, Shape, boundary_rows, condition_rows, residual_rows
from ..design import (
    MAX_COMMAND_LENGTH,
    DesignError,
    ShapedDesign,
    check_command_cap,
    scan_shortest,
)
from ..modes import Modes
from .lp import (
    MAX_ROUNDS,
    S_NODES_PER_TERM,
    V_NODES_PER_TERM,
    VELOCITY_SLACK,
    Exchange,
    chebyshev_nodes,
    check_limits,
    condition_count,
    enlarged_basis,
    linear_program,
    plus_minus,
    polish,
    unit_rhs,
)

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
#: radian of the residual's phase across it (see :meth:`ModeBand.count`).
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


#: Rows per node that the row generation of :func:`linear_program` starts with and adds at once in
#: :func:`robust`: three of the polygon's directions pin the residual's phase and size.
POLYGON_ROWS = 3


#: Relative margin below max_acceleration that the LP of :func:`robust` aims at, so that
#: the continuous peak is rarely above the limit when the nodes are not.
ACCELERATION_MARGIN = 1e-4


#: Weight of the peak |g| against the residual in the robust LP, in units of
#: residual_tolerance / limit: it costs the residual at most this fraction of the
#: tolerance (see :func:`_most_robust`).
TIE_BREAK = 1e-3


#: Frequencies per call when a band is evaluated (bounds the memory of the kernels).
BAND_CHUNK = 2048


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
        refined by zooming (:func:`local_maxima`).

    Returns
    -------
    tuple of numpy.ndarray
        Frequencies and residuals over U / omega (:func:`.shape.normalised_amplitude`).

    """
    def value(w):
        rows = _band_rows(shape.basis, w, zeta, tau)
        return np.linalg.norm(rows @ shape.coefficients, axis=1)

    grid, rows = _band_grid(shape.basis, lo, hi, zeta, tau, count)
    return local_maxima(value, grid, np.linalg.norm(rows @ shape.coefficients, axis=1))


@lru_cache(maxsize=16)
def _band_grid(basis: Basis, lo: float, hi: float, zeta: float, tau: float, count: int):
    """Return the grid of :func:`band_maxima` and its rows: the same in every round."""
    grid = np.linspace(lo, hi, count) if hi > lo else np.array([lo])
    rows = _band_rows(basis, grid, zeta, tau)
    rows.setflags(write=False)
    return grid, rows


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
class ModeBand:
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


def _robust_rows(basis: Basis, tau: float, bands: list[ModeBand], nodes: list[np.ndarray],
                 directions: np.ndarray, weight: float, s_rows):
    """Return the inequality rows of the robust LP, their right-hand side and groups.

    The variables are the coefficients, t and r. ``|<u_k, M Z(omega) / U>| <= weight r``
    for the ``directions`` u_k at the band ``nodes`` (one group per node), then
    ``s_rows`` = (rows, rhs, groups) of :meth:`Exchange.s_rows` in the coefficients and
    t.
    """
    n = basis.size
    polygon = np.vstack([np.einsum('kj,mjn->mkn', directions,
                                   _band_rows(basis, w, b.zeta, tau)).reshape(-1, n)
                         for b, w in zip(bands, nodes, strict=True)])
    count = sum(w.size for w in nodes)
    rows, rhs, groups = s_rows
    return (np.vstack([np.hstack([plus_minus(polygon), np.zeros((2 * len(polygon), 1)),
                                  np.full((2 * len(polygon), 1), -weight)]),
                       np.hstack([rows, np.zeros((len(rows), 1))])]),
            np.concatenate([np.zeros(2 * len(polygon)), rhs]),
            np.concatenate([np.tile(np.repeat(np.arange(count), len(directions)), 2),
                            count + groups]))


def _most_robust(basis: Basis, eq_rows: np.ndarray, eq_count: int, tau: float,
                 bands: list[ModeBand], limit: float, tolerance: float, state: Exchange,
                 checks: list[ModeBand] = ()):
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
    rhs = unit_rhs(eq_rows)
    a_eq = np.hstack([eq_rows, np.zeros((eq_rows.shape[0], 2))])
    s_screen = s_nodes(basis, SCREEN_S_PER_TERM)
    a_ub, b_ub, _ = _robust_rows(
        basis, tau, bands,
        [chebyshev_nodes(b.lo, b.hi, -(-b.count(tau) // 4) + 1) for b in bands],
        polygon_directions(SCREEN_DIRECTIONS), 1.0,
        Exchange(s_screen, np.zeros(0)).s_rows(basis))
    cost = np.zeros(n + 2)
    cost[-1] = 1.0
    free = [(None, None)] * n
    # Any shape within rho of every band frequency meets these rows with r = rho.
    x = linear_program(cost, a_ub, b_ub, a_eq, rhs, free + [(0.0, limit), (0.0, None)], None)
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
        x = linear_program(cost, a_ub, b_ub, a_eq, rhs, free + [(0.0, g_level), (0.0, None)],
                           groups, per_group, x if state.guess is None else state.guess,
                           stop=tolerance + cost[-2] * g_level)
        if x is None:
            return None, np.inf, np.inf
        state.guess = x
        # Any shape within rho of every band frequency meets the polygon with
        # r = rho / shrink and any t: so this is a lower bound too.
        bound = max(bound, shrink * (x[-1] + cost[-2] * (x[-2] - g_level)))
        if x[-1] > tolerance:
            return None, bound, np.inf
        coef = polish(eq_rows, rhs, x[:n], eq_count)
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


def robust(family: Family, modes: Modes, max_velocity: float, max_acceleration: float,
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
    family : Family
        The PIC or WIC family.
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
        :func:`..design.scan_shortest`; the polygon's margin makes it slightly longer than with an
        exact circle.

    Raises
    ------
    DesignError
        For invalid arguments, or a spec that no command length up to
        the longest length searched meets; the message gives the least worst residual that the
        LP proves at the best length tried.

    """
    check_limits(max_velocity, max_acceleration)
    if not 0.0 <= frequency_tolerance < 1.0:
        raise DesignError('frequency_tolerance must satisfy 0 <= value < 1, '
                          f'got {frequency_tolerance!r}')
    if not 0.0 < residual_tolerance < 1.0:
        raise DesignError('residual_tolerance must satisfy 0 < value < 1, '
                          f'got {residual_tolerance!r}')
    if not 0.0 <= damping_tolerance < 1.0:
        raise DesignError('damping_tolerance must satisfy 0 <= value < 1, '
                          f'got {damping_tolerance!r}')
    basis = enlarged_basis(family, condition_count(modes, derivative_modes), excess)

    def lines(count):
        """Return the bands of every mode at ``count`` damping ratios across its band."""
        out = []
        for w, z in zip(modes.omega, modes.zeta, strict=True):
            zetas = np.unique(np.clip(np.linspace(z - damping_tolerance, z + damping_tolerance,
                                                  count if damping_tolerance else 1),
                                      0.0, max(z, ZETA_MAX)))
            out += [ModeBand(w * (1.0 - frequency_tolerance), w * (1.0 + frequency_tolerance),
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
    state = Exchange(s_nodes(basis, S_NODES_PER_TERM), s_nodes(basis, V_NODES_PER_TERM),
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
    return ShapedDesign(family.name, Shape(basis, coef), tau,
                        max_velocity / max(1.0, peak_v), modes)
