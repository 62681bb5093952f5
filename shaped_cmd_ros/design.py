"""Design of the PIC and WIC accelerate segment: command length and velocity.

The accelerate segment takes the machine from rest to the cruise velocity U in tau
seconds. With ``command_length`` 0 tau is the shortest that keeps |f| within
``max_acceleration`` (paper Sec. 4.1.1) and the velocity within ``max_velocity`` in both
the accelerate and the decelerate segment (:func:`speed_ratio`); with an explicit tau whose
velocity leaves that range, U is lowered so that the peak speed is ``max_velocity``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .commands.shape import Family, Shape, SingularDesign, condition_rows, solve_shape
from .modes import Modes

#: Relative resolution of the shortest command length.
TAU_RTOL = 1e-5
#: Ratio between command lengths tried before bisection; a feasible window narrower than
#: this between two infeasible lengths can be missed, which the fine scan below the
#: result (:func:`scan_shortest`) makes up for.
TAU_SCAN_RATIO = 1.04
#: The fine scan of :func:`shortest_tau`: every length ``U / a_max * TAU_FINE_RATIO^k``
#: within TAU_FINE_SPAN (relative) below the result is tried, and again below any
#: shorter one it finds. Many modes make the square system nearly singular, and the
#: feasible lengths then come in windows as narrow as one step of 0.2 % (30 modes: 21.24
#: s from the coarse scan, 17.77 s feasible).
TAU_FINE_RATIO = 1.002
TAU_FINE_SPAN = 0.15
#: Default longest command length [s] of every design (``max_command_length``).
MAX_COMMAND_LENGTH = 60.0


class DesignError(ValueError):
    """A design request that cannot be met; the message says why and what would work."""


@dataclass(frozen=True)
class ShapedDesign:
    """A designed accelerate segment.

    Attributes
    ----------
    method : str
        The family's name, ``pic`` or ``wic``.
    shape : Shape
        Unit-integral shape on normalised time.
    tau : float
        Command length [s].
    velocity : float
        U, the velocity reached at the end of the segment [m/s]: the cruise velocity of a
        move long enough to reach it.
    modes : Modes
        The design modes (virtual ones included): left at rest, or, for a band design,
        within its residual tolerance over its frequency band.

    """

    method: str
    shape: Shape
    tau: float
    velocity: float
    modes: Modes

    @property
    def peak_acceleration(self) -> float:
        """Return max |f| [m/s^2] of the segment."""
        return self.velocity * self.shape.peak() / self.tau

    @property
    def peak_velocity(self) -> float:
        """Return the largest |v| [m/s] of the accelerate and decelerate segments.

        That is ``velocity * speed_ratio(shape)`` (>= velocity), see :func:`speed_ratio`.
        """
        return self.velocity * speed_ratio(self.shape)


def unit_shape(family: Family, modes: Modes, tau: float,
               derivative_modes: Modes | None = None) -> Shape:
    """Return the unit-integral PIC or WIC shape of length ``tau`` [s].

    Raises
    ------
    SingularDesign
        When no such shape exists at this tau.

    """
    conditions = 2 * (len(modes) + (len(derivative_modes) if derivative_modes else 0))
    basis = family.basis_for(conditions)
    rows = condition_rows(basis, modes, tau, derivative_modes)
    return solve_shape(basis, rows, conditions)


def speed_ratio(g: Shape) -> float:
    """Return the largest |v| / U of a move's shaped segments: ``max(max G, 1 - min G)``.

    G, the integral of g, is the accelerate segment's velocity over U; the decelerate
    segment is -g, whose velocity is ``U (1 - G)``. So both stay within U exactly when
    ``0 <= G <= 1``, and a shape with ``G < 0`` (the trolley backs up first) overshoots U
    on the way down. The ratio is >= 1 (G(0) = 0, G(1) = 1); U = max_velocity / ratio
    keeps both segments within max_velocity, and so does any velocity change between two
    cruise velocities in [0, U] of one sign (retargeting): from V0 to V1 the velocity
    ``V0 + (V1 - V0) G`` stays within ``U * ratio``.
    """
    low, high = g.extrema(-1)
    return max(high, 1.0 - low)


#: Velocity overshoot [fraction of U] that the shortest square design accepts (U is then
#: lowered by as much, so the limit holds to the extrema's 1e-10).
SPEED_SLACK = 1e-9


def _peak_ratio(family, modes, tau, derivative_modes):
    """Return (max|g|, speed_ratio, shape) at tau, with infinities where no shape exists."""
    try:
        g = unit_shape(family, modes, tau, derivative_modes)
    except SingularDesign:
        return np.inf, np.inf, None
    return g.peak(), speed_ratio(g), g


def scan_shortest(trial, lo: float, cap: float, rtol: float, fine_span: float = 0.0):
    """Return (tau, trial(tau)) for the shortest tau in (lo, cap] where trial succeeds.

    ``trial(tau)`` returns None where tau is infeasible. tau is scanned up from ``lo`` by
    :data:`TAU_SCAN_RATIO`, then the first bracket is bisected to ``rtol``; the result is
    its feasible end. With ``fine_span`` > 0, the lengths ``lo TAU_FINE_RATIO^k`` within
    ``fine_span`` below the result are then tried from the lowest up; the first that
    succeeds is bisected against the one below it and the fine scan repeats below the
    new result. So no length of that grid within ``fine_span`` below the result
    succeeds; a feasible window further below, with no feasible length of the grid in
    between, can still be missed. Returns None when no tau up to ``cap`` succeeds.
    """
    grid0 = lo
    hi = lo
    while True:
        hi = min(hi * TAU_SCAN_RATIO, cap)
        found = trial(hi)
        if found is not None:
            break
        if hi >= cap:
            return None
        lo = hi
    hi, found = _bisect(trial, lo, hi, found, rtol)
    while fine_span > 0.0:
        step = math.log(TAU_FINE_RATIO)
        first = math.ceil(math.log(max(hi * (1.0 - fine_span), grid0) / grid0) / step)
        last = math.floor(math.log(hi * (1.0 - rtol) / grid0) / step)
        for k in range(max(first, 1), last + 1):
            result = trial(grid0 * TAU_FINE_RATIO ** k)
            if result is not None:
                hi, found = _bisect(trial, grid0 * TAU_FINE_RATIO ** (k - 1),
                                    grid0 * TAU_FINE_RATIO ** k, result, rtol)
                break
        else:
            break
    return hi, found


def _bisect(trial, lo: float, hi: float, found, rtol: float):
    """Return (tau, trial(tau)) at the feasible end of [lo, hi] bisected to ``rtol``."""
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        result = trial(mid)
        if result is None:
            lo = mid
        else:
            hi, found = mid, result
    return hi, found


def check_command_cap(max_command_length: float, rigid: float) -> None:
    """Raise DesignError unless ``max_command_length`` [s] exceeds U / a_max = ``rigid``."""
    if not max_command_length > rigid:
        raise DesignError(f'max_command_length {max_command_length:.4g} s is not above U / '
                          f'a_max = {rigid:.4g} s, the shortest any command can be: raise '
                          'it, max_acceleration, or lower max_velocity')


def shortest_tau(family: Family, modes: Modes, velocity: float, max_acceleration: float,
                 derivative_modes: Modes | None = None,
                 max_command_length: float = MAX_COMMAND_LENGTH) -> float:
    """Return the shortest tau [s] whose segment of velocity change U stays within limits.

    Within limits: |f| <= max_acceleration, and the velocity stays within [0, U] in the
    accelerate and in the decelerate segment (:func:`speed_ratio` within 1 +
    :data:`SPEED_SLACK`). Scans tau up from the rigid-body bound U / a_max by
    :data:`TAU_SCAN_RATIO` up to ``max_command_length``, bisects the first bracket to
    :data:`TAU_RTOL`, then scans :data:`TAU_FINE_SPAN` below the result finely
    (:func:`scan_shortest`). The result is the feasible end of a bracket, so it never
    exceeds the limits.
    """
    def feasible(tau):
        try:
            g = unit_shape(family, modes, tau, derivative_modes)
        except SingularDesign:
            return False
        # The velocity's extrema only where the acceleration passes: most trials fail it.
        return (velocity * g.peak() / tau <= max_acceleration
                and speed_ratio(g) <= 1.0 + SPEED_SLACK)

    rigid = velocity / max_acceleration
    check_command_cap(max_command_length, rigid)
    found = scan_shortest(lambda tau: True if feasible(tau) else None, rigid,
                          max_command_length, TAU_RTOL, TAU_FINE_SPAN)
    if found is None:
        raise DesignError(f'no command length up to max_command_length '
                          f'{max_command_length:g} s keeps the {family.name} within '
                          f'max_acceleration {max_acceleration:g} m/s^2 and max_velocity: '
                          'raise max_command_length or max_acceleration, lower '
                          'max_velocity, or leave out the lowest modes')
    return found[0]


def design_shaped(family: Family, modes: Modes, max_velocity: float, max_acceleration: float,
                  command_length: float = 0.0,
                  derivative_modes: Modes | None = None,
                  max_command_length: float = MAX_COMMAND_LENGTH) -> ShapedDesign:
    """Design the accelerate segment of a PIC or WIC move.

    Parameters
    ----------
    family : Family
        The PIC or WIC family (:data:`..commands.pic.FAMILY`, ...).
    modes : Modes
        Modes to cancel (virtual frequencies included).
    max_velocity, max_acceleration : float
        Limits [m/s], [m/s^2], > 0.
    command_length : float
        tau [s]; 0 for the shortest within both limits with U = max_velocity.
    derivative_modes : Modes, optional
        Modes that also get the zero-derivative constraints (Eq. 18).
    max_command_length : float
        Longest tau [s] allowed, explicit or searched.

    Notes
    -----
    U is ``max_velocity / speed_ratio`` (:func:`speed_ratio`): with an explicit tau whose
    velocity G leaves [0, 1] (above 1 in the accelerate segment, below 0 and so above 1 in
    the decelerate one), that lowers U so that the peak speed of either segment is
    max_velocity; the shortest tau has a ratio within 1 + :data:`SPEED_SLACK`.

    Raises
    ------
    DesignError
        An explicit tau whose segment would exceed ``max_acceleration`` (the message
        names the shortest admissible tau) or that exceeds ``max_command_length``, or no
        admissible tau at all.

    """
    if command_length > max_command_length:
        raise DesignError(f'command_length {command_length:g} s exceeds max_command_length '
                          f'{max_command_length:g} s: shorten it or raise max_command_length')
    if command_length <= 0.0:
        tau = shortest_tau(family, modes, max_velocity, max_acceleration, derivative_modes,
                           max_command_length)
        g = unit_shape(family, modes, tau, derivative_modes)
        return ShapedDesign(family.name, g, tau, max_velocity / speed_ratio(g), modes)
    g_peak, speed, g = _peak_ratio(family, modes, command_length, derivative_modes)
    if g is None:
        raise DesignError(f'no {family.name} of command_length {command_length:g} s cancels '
                          'these modes (singular conditions); try a slightly different one')
    velocity = max_velocity / speed
    need = velocity * g_peak / command_length
    if need > max_acceleration * (1.0 + 1e-9):
        tau_min = shortest_tau(family, modes, max_velocity, max_acceleration, derivative_modes,
                               max_command_length)
        raise DesignError(
            f'command_length {command_length:g} s needs {need:.4g} m/s^2 > max_acceleration '
            f'{max_acceleration:g}; the shortest admissible command_length is {tau_min:.4f} s')
    return ShapedDesign(family.name, g, command_length, velocity, modes)
