"""The shortest command that still cancels every design mode exactly (``minimum_time``).

Every condition of the square design holds exactly; with excess basis terms the
conditions leave a family of shapes, and among those the LP finds the least peak |g| (a
minimax problem); tau is the shortest whose best shape keeps
``|f| = (U / tau) |g| <= max_acceleration`` and ``0 <= G <= 1`` (the velocity of both the
accelerate and the decelerate segment within U).
"""

from __future__ import annotations

import numpy as np

from ..commands.maxima import s_nodes
from ..commands.shape import Basis, Family, Shape, condition_rows
from ..design import (
    MAX_COMMAND_LENGTH,
    TAU_RTOL,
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
    check_limits,
    condition_count,
    enlarged_basis,
    linear_program,
    minimise_last,
    polish,
    unit_rhs,
)


def _least_peak(basis: Basis, rows: np.ndarray, residual_count: int, limit: float,
                state: Exchange):
    """Return (coefficients, speed ratio) meeting ``rows`` with peak |g| within ``limit``.

    The LP minimises t subject to ``|g| <= t`` and ``0 <= G <= 1`` at the nodes and the
    equality ``rows``. Rounds stop once the decision is clear: when an LP's t (a lower
    bound on the least peak, its nodes being a subset of [0, 1]) exceeds ``limit``, or
    when the continuous peaks are within the limits (|g| within ``limit`` times the
    velocity overshoot that lowers U). Returns None for the coefficients when no shape
    was found within ``limit``.
    """
    cost, bounds = minimise_last(basis.size)
    rhs = unit_rhs(rows)
    a_eq = np.hstack([rows, np.zeros((rows.shape[0], 1))])
    for _ in range(MAX_ROUNDS):
        a_ub, b_ub, groups = state.s_rows(basis)
        x = linear_program(cost, a_ub, b_ub, a_eq, rhs, bounds, groups, guess=state.guess,
                           stop=limit)
        if x is None or x[-1] > limit:
            return None, np.inf
        state.guess = x
        coef = polish(rows, rhs, x[:-1], residual_count)
        if coef is None:
            return None, np.inf
        peak_g, peak_v = state.check_s(basis, coef, x[-1] * (1.0 + 1e-12))
        if peak_v <= 1.0 + VELOCITY_SLACK and peak_g <= limit * max(1.0, peak_v):
            return coef, peak_v
    return None, np.inf


def minimum_time(family: Family, modes: Modes, max_velocity: float, max_acceleration: float,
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
    family : Family
        The PIC or WIC family.
    modes : Modes
        Modes to cancel (virtual frequencies included).
    max_velocity, max_acceleration : float
        Limits [m/s], [m/s^2], > 0.
    derivative_modes : Modes, optional
        Modes that also get the zero-derivative constraints (Eq. 18).
    excess : int, optional
        Basis terms beyond the square design, >= 0 (even for the WIC); by default
        ``family.minimum_time_excess``. 0 gives the square design.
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
    check_limits(max_velocity, max_acceleration)
    conditions = condition_count(modes, derivative_modes)
    excess = family.minimum_time_excess if excess is None else excess
    basis = enlarged_basis(family, conditions, excess)
    state = Exchange(s_nodes(basis, S_NODES_PER_TERM), s_nodes(basis, V_NODES_PER_TERM))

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
                          f'{max_command_length:g} s lets a {family.name} with {excess} excess '
                          'terms cancel these modes within max_acceleration '
                          f'{max_acceleration:g} m/s^2 and max_velocity: raise '
                          'max_command_length or max_acceleration, lower max_velocity, or '
                          'leave out the lowest modes')
    tau, (coef, peak_v) = found
    return ShapedDesign(family.name, Shape(basis, coef), tau,
                        max_velocity / max(1.0, peak_v), modes)
