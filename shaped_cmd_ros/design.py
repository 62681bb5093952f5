"""Design of the PIC and WIC accelerate segment: command length and velocity.

The accelerate segment takes the machine from rest to the cruise velocity U in tau
seconds. With ``command_length`` 0 tau is the shortest that keeps |f| within
``max_acceleration`` (paper Sec. 4.1.1); U is ``max_velocity`` unless the shape's velocity
overshoots its final value, in which case U is lowered so that the peak velocity is
``max_velocity``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .commands import pic, shape, wic
from .modes import Modes

FAMILIES = {'pic': pic.basis_for, 'wic': wic.basis_for}

#: Relative resolution of the shortest command length.
TAU_RTOL = 1e-5
#: Ratio between command lengths tried before bisection; a feasible window narrower than
#: this between two infeasible lengths can be missed (none was seen in the tests).
TAU_SCAN_RATIO = 1.04
TAU_SCAN_MAX = 1e4


class DesignError(ValueError):
    """A design request that cannot be met; the message says why and what would work."""


@dataclass(frozen=True)
class ShapedDesign:
    """A designed accelerate segment.

    Attributes
    ----------
    method : str
        ``pic`` or ``wic``.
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
    shape: shape.Shape
    tau: float
    velocity: float
    modes: Modes

    @property
    def peak_acceleration(self) -> float:
        """Return max |f| [m/s^2] of the segment."""
        return self.velocity * self.shape.peak() / self.tau

    @property
    def peak_velocity(self) -> float:
        """Return the largest velocity [m/s] during the segment (>= velocity)."""
        return self.velocity * self.shape.peak(-1)

    @property
    def peak_jerk(self) -> float:
        """Return max |f'| [m/s^3] of the segment."""
        return self.velocity * self.shape.peak(1) / self.tau ** 2


def unit_shape(method: str, modes: Modes, tau: float,
               derivative_modes: Modes | None = None) -> shape.Shape:
    """Return the unit-integral PIC or WIC shape of length ``tau`` [s].

    Raises
    ------
    shape.SingularDesign
        When no such shape exists at this tau.

    """
    conditions = 2 * (len(modes) + (len(derivative_modes) if derivative_modes else 0))
    basis = FAMILIES[method](conditions)
    rows = shape.condition_rows(basis, modes, tau, derivative_modes)
    return shape.solve_shape(basis, rows, conditions)


def _peak_ratio(method, modes, tau, derivative_modes):
    """Return (max|g|, max|G|, shape) at tau, with infinities where no shape exists."""
    try:
        g = unit_shape(method, modes, tau, derivative_modes)
    except shape.SingularDesign:
        return np.inf, np.inf, None
    return g.peak(), g.peak(-1), g


def scan_shortest(trial, lo: float, cap: float, rtol: float):
    """Return (tau, trial(tau)) for the shortest tau in (lo, cap] where trial succeeds.

    ``trial(tau)`` returns None where tau is infeasible. tau is scanned up from ``lo`` by
    :data:`TAU_SCAN_RATIO` (a feasible window narrower than that between two
    infeasible lengths can be missed), then the
    first bracket is bisected to ``rtol``; the result is its feasible end. Returns None
    when no tau up to ``cap`` succeeds.
    """
    hi = lo
    while True:
        hi = min(hi * TAU_SCAN_RATIO, cap)
        found = trial(hi)
        if found is not None:
            break
        if hi >= cap:
            return None
        lo = hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        result = trial(mid)
        if result is None:
            lo = mid
        else:
            hi, found = mid, result
    return hi, found


def shortest_tau(method: str, modes: Modes, velocity: float, max_acceleration: float,
                 derivative_modes: Modes | None = None) -> float:
    """Return the shortest tau [s] whose segment of velocity change U stays within limits.

    Within limits: |f| <= max_acceleration, and the velocity never exceeds U (a shape
    whose velocity overshoots its final value would break max_velocity when U is the
    cruise velocity). Scans tau up from the rigid-body bound U / a_max by
    :data:`TAU_SCAN_RATIO`, then bisects the first bracket to :data:`TAU_RTOL`. The
    result is the feasible end of the bracket, so it never exceeds the limits.
    """
    def feasible(tau):
        g_peak, v_peak, _ = _peak_ratio(method, modes, tau, derivative_modes)
        return velocity * g_peak / tau <= max_acceleration and v_peak <= 1.0 + 1e-9

    rigid = velocity / max_acceleration
    found = scan_shortest(lambda tau: True if feasible(tau) else None, rigid,
                          TAU_SCAN_MAX * rigid, TAU_RTOL)
    if found is None:
        raise DesignError(f'no command length up to {TAU_SCAN_MAX * rigid:.3g} s keeps the '
                          f'{method} within max_acceleration {max_acceleration:g} m/s^2')
    return found[0]


def design_shaped(method: str, modes: Modes, max_velocity: float, max_acceleration: float,
                  command_length: float = 0.0,
                  derivative_modes: Modes | None = None) -> ShapedDesign:
    """Design the accelerate segment of a PIC or WIC move.

    Parameters
    ----------
    method : str
        ``pic`` or ``wic``.
    modes : Modes
        Modes to cancel (virtual frequencies included).
    max_velocity, max_acceleration : float
        Limits [m/s], [m/s^2], > 0.
    command_length : float
        tau [s]; 0 for the shortest within both limits with U = max_velocity.
    derivative_modes : Modes, optional
        Modes that also get the zero-derivative constraints (Eq. 18).

    Notes
    -----
    With an explicit tau whose shape overshoots its final velocity, U is lowered to
    ``max_velocity / overshoot`` so that the peak velocity is max_velocity.

    Raises
    ------
    DesignError
        An explicit tau whose segment would exceed ``max_acceleration`` (the message
        names the shortest admissible tau), or no admissible tau at all.

    """
    if command_length <= 0.0:
        tau = shortest_tau(method, modes, max_velocity, max_acceleration, derivative_modes)
        return ShapedDesign(method, unit_shape(method, modes, tau, derivative_modes), tau,
                            max_velocity, modes)
    g_peak, v_peak, g = _peak_ratio(method, modes, command_length, derivative_modes)
    if g is None:
        raise DesignError(f'no {method} of command_length {command_length:g} s cancels '
                          'these modes (singular conditions); try a slightly different one')
    velocity = max_velocity / max(1.0, v_peak)
    need = velocity * g_peak / command_length
    if need > max_acceleration * (1.0 + 1e-9):
        tau_min = shortest_tau(method, modes, max_velocity, max_acceleration, derivative_modes)
        raise DesignError(
            f'command_length {command_length:g} s needs {need:.4g} m/s^2 > max_acceleration '
            f'{max_acceleration:g}; the shortest admissible command_length is {tau_min:.4f} s')
    return ShapedDesign(method, g, command_length, velocity, modes)
