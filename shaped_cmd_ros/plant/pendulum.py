"""Multiple pendulum hanging from a trolley: nonlinear model, linear modes, integrator.

N point masses m_1..m_N [kg], numbered from the top, hang on rigid massless cables of
lengths l_1..l_N [m]; cable 1 hangs from a trolley at horizontal position u(t) [m]. The
trolley is an ideal actuator: it follows the commanded acceleration u''(t) [m/s^2], the
input, exactly. This is the plant of Alshaya and Alhazza 2022 (MSSP 168, Eq. 22), with
viscous joint damping added.

Conventions: x points along the rail, y upward. theta_i [rad] is the angle of cable i
from the downward vertical, counterclockwise positive, so theta_i > 0 moves every mass
below cable i towards +x::

    x_k = u + sum_{i<=k} l_i sin(theta_i),    y_k = -sum_{i<=k} l_i cos(theta_i).

With mu_i = sum_{p>=i} m_p, the mass carried by cable i, Lagrange's equations are::

    sum_j mu_max(i,j) l_i l_j (theta_j'' cos(theta_i - theta_j)
                               + theta_j'^2 sin(theta_i - theta_j))
        + g mu_i l_i sin(theta_i) = -u'' mu_i l_i cos(theta_i) + Q_i.

The input enters with a minus sign: in the trolley frame every mass feels the inertial
force -m_k u'', so a trolley accelerating towards +x swings the masses towards -x: from
rest, theta_1'' = -u'' / l_1 and the lower cables follow.

Joint damping: joint i joins cable i-1 to cable i (joint 1 is the trolley pivot, where
cable 0 is the trolley with theta_0' = 0). It applies the viscous torque
-c_i (theta_i' - theta_{i-1}') [N m] to cable i and the reaction to cable i-1, with
c_i [N m s/rad]. The generalised forces follow from the Rayleigh dissipation function
D = 1/2 sum_i c_i (theta_i' - theta_{i-1}')^2 as Q = -dD/dtheta' = -C theta', with C
symmetric, tridiagonal and positive semidefinite.

The trolley's position u and velocity u' appear nowhere in these equations, only u''
does: L depends on u' through ``1/2 m_total u'^2 + u' sum_i mu_i l_i cos(theta_i)
theta_i'``, and the term ``-u' mu_i l_i sin(theta_i) theta_i'`` that it adds to
d/dt dL/dtheta_i' is cancelled by the same term in dL/dtheta_i (the rail is uniform and
a uniformly moving frame is inertial). So a drive may put the trolley's position and
velocity back on the setpoint (:class:`~shaped_cmd_ros.plant.drive.IdealDrive` does)
without changing the swing at all; test_pendulum.py checks it with a Lagrangian that
contains u'.

The state is one flat array ``[u, u', theta_1..theta_N, theta_1'..theta_N']`` in
[m, m/s, rad, rad/s]; :func:`make_state` and :func:`split_state` build and unpack it.
The equations are evaluated and integrated by the compiled kernels of
:mod:`shaped_cmd_ros.plant.kernels`, which the servo drive shares.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.linalg

from ..modes import Modes, one_or_each
from . import kernels

# RK4 substeps per sample. At 1 kHz one is plenty: on the quintuple rig the RK4 error is
# 5e-10 rad over 3 s, far below the 1.6e-6 rad from interpolating a 1 kHz sampled input
# (both measured in test_pendulum.py).
DEFAULT_SUBSTEPS = 1


class _Coefficients(NamedTuple):
    """Configuration-independent factors of the equations of motion, precomputed once."""

    inertia: np.ndarray  # (N, N) mu_max(i,j) l_i l_j [kg m^2]
    gravity_torque: np.ndarray  # (N,) g mu_i l_i [N m]
    input_gain: np.ndarray  # (N,) mu_i l_i [kg m]
    damping: np.ndarray  # (N, N) C [N m s/rad]


@dataclass(frozen=True)
class Pendulum:
    """Parameters of an N-fold pendulum hanging from a trolley.

    Parameters
    ----------
    masses : tuple of float
        Point masses m_1..m_N from the top [kg], finite and > 0.
    lengths : tuple of float
        Cable lengths l_1..l_N from the top [m], finite and > 0, one per mass.
    gravity : float
        Gravitational acceleration g [m/s^2], finite and > 0.
    joint_damping : tuple of float
        Viscous damping c_1..c_N of the joints [N m s/rad], finite and >= 0; joint 1 is
        the trolley pivot. A single value applies to every joint; the expanded tuple of N
        values is stored.

    Raises
    ------
    ValueError
        With a message naming the offending field.

    """

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    gravity: float = 9.81
    joint_damping: tuple[float, ...] = (0.0,)

    def __post_init__(self):
        if np.size(self.masses) == 0:
            raise ValueError('masses: at least one mass is required')
        masses = _vector(self.masses, 'masses')
        lengths = _vector(self.lengths, 'lengths')
        damping = _vector(self.joint_damping, 'joint_damping')
        if np.any(masses <= 0.0):
            raise ValueError(f'masses: must be > 0 kg, got {masses.tolist()}')
        if np.any(lengths <= 0.0):
            raise ValueError(f'lengths: must be > 0 m, got {lengths.tolist()}')
        if lengths.size != masses.size:
            raise ValueError(f'lengths: expected {masses.size} values (one per mass), '
                             f'got {lengths.size}')
        try:
            gravity = float(self.gravity)
        except (TypeError, ValueError):
            raise ValueError(f'gravity: expected a number, got {self.gravity!r}') from None
        if not (np.isfinite(gravity) and gravity > 0.0):
            raise ValueError(f'gravity: must be finite and > 0 m/s^2, got {gravity}')
        damping = one_or_each(damping, masses.size, 'joint_damping', 'joint')
        if np.any(damping < 0.0):
            raise ValueError(f'joint_damping: must be >= 0 N m s/rad, got {damping.tolist()}')
        object.__setattr__(self, 'masses', tuple(masses.tolist()))
        object.__setattr__(self, 'lengths', tuple(lengths.tolist()))
        object.__setattr__(self, 'gravity', gravity)
        object.__setattr__(self, 'joint_damping', tuple(damping.tolist()))

    @property
    def n(self) -> int:
        """Return the number N of masses (and of cables, angles and joints)."""
        return len(self.masses)

    @cached_property
    def _coefficients(self) -> _Coefficients:
        # cached_property writes the instance __dict__ directly, which a frozen dataclass
        # allows: the factors are computed once per pendulum, not once per RHS call.
        m = np.array(self.masses)
        lengths = np.array(self.lengths)
        c = np.array(self.joint_damping)
        mu = np.cumsum(m[::-1])[::-1]
        index = np.arange(self.n)
        inertia = mu[np.maximum.outer(index, index)] * np.outer(lengths, lengths)
        # D = 1/2 sum c_i (w_i - w_{i-1})^2: joint i couples cables i-1 and i.
        below = np.append(c[1:], 0.0)
        damping = np.diag(c + below) - np.diag(c[1:], 1) - np.diag(c[1:], -1)
        coefficients = _Coefficients(inertia, self.gravity * mu * lengths,
                                     mu * lengths, damping)
        for array in coefficients:
            array.setflags(write=False)
        return coefficients


@dataclass(frozen=True, eq=False)
class LinearModes:
    """Modes of the pendulum linearised about the hanging rest.

    In the coordinates q with theta = shapes @ q, each mode obeys
    ``q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = participation_i u''``.

    Attributes
    ----------
    omega : numpy.ndarray
        (N,) natural frequencies [rad/s], ascending.
    zeta : numpy.ndarray
        (N,) damping ratios [-]: the diagonal of the modal damping matrix over
        2 omega_i. Exact only when that matrix is diagonal; this neglects the coupling of
        modes by the joint damping, which is small for light damping. Zero when undamped.
    shapes : numpy.ndarray
        (N, N) mass-normalised mode shapes [rad per unit q], one per column, so that
        ``shapes.T @ M0 @ shapes`` is the identity; each column has its largest-magnitude
        entry positive.
    participation : numpy.ndarray
        (N,) modal participation of the input, ``shapes.T @ b0`` [kg^(1/2)], so q is in
        [kg^(1/2) m].

    """

    omega: np.ndarray
    zeta: np.ndarray
    shapes: np.ndarray
    participation: np.ndarray

    def as_modes(self) -> Modes:
        """Return the frequencies and damping ratios as a :class:`~shaped_cmd_ros.modes.Modes`.

        Returns
        -------
        Modes
            The input of the command designs.

        Raises
        ------
        ValueError
            If a damping ratio is >= 1 or two frequencies coincide.

        """
        return Modes(self.omega, self.zeta)


def make_state(p: Pendulum, u=0.0, u_dot=0.0, theta=0.0, omega=0.0) -> np.ndarray:
    """Return a flat state vector.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    u : float
        Trolley position [m].
    u_dot : float
        Trolley velocity [m/s].
    theta : float or array_like
        (N,) cable angles [rad]; a scalar applies to every cable.
    omega : float or array_like
        (N,) cable angular velocities [rad/s]; a scalar applies to every cable.

    Returns
    -------
    numpy.ndarray
        ``[u, u_dot, theta_1..theta_N, omega_1..omega_N]``, shape (2 + 2N,).

    """
    n = p.n
    state = np.empty(2 + 2 * n)
    state[0] = u
    state[1] = u_dot
    state[2:2 + n] = np.broadcast_to(np.asarray(theta, dtype=float), (n,))
    state[2 + n:] = np.broadcast_to(np.asarray(omega, dtype=float), (n,))
    return state


def split_state(p: Pendulum, state):
    """Unpack one state vector or an array of them (last axis) into its parts.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    state : array_like
        (..., 2 + 2N) states, for instance the output of :func:`simulate`.

    Returns
    -------
    u, u_dot, theta, omega : numpy.ndarray
        Views of shape (...), (...), (..., N), (..., N) in [m, m/s, rad, rad/s].

    """
    state = np.asarray(state, dtype=float)
    n = p.n
    if state.shape[-1:] != (2 + 2 * n,):
        raise ValueError(f'state: expected a last axis of {2 + 2 * n} values, '
                         f'got shape {state.shape}')
    return state[..., 0], state[..., 1], state[..., 2:2 + n], state[..., 2 + n:]


def mass_matrix(p: Pendulum, theta) -> np.ndarray:
    """Return the configuration-dependent mass matrix of the angles.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    theta : array_like
        (N,) cable angles [rad].

    Returns
    -------
    numpy.ndarray
        (N, N) symmetric positive definite ``mu_max(i,j) l_i l_j cos(theta_i - theta_j)``
        [kg m^2].

    """
    theta = np.ascontiguousarray(theta, dtype=float)
    mass, _, _ = kernels.assemble(*p._coefficients, theta, np.zeros_like(theta))
    return mass


def accelerations(p: Pendulum, theta, omega, u_ddot) -> np.ndarray:
    """Return the angular accelerations of the nonlinear equations of motion.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    theta : array_like
        (N,) cable angles [rad].
    omega : array_like
        (N,) cable angular velocities [rad/s].
    u_ddot : float
        Trolley acceleration [m/s^2].

    Returns
    -------
    numpy.ndarray
        (N,) theta'' [rad/s^2].

    """
    return kernels.prescribed_accelerations(
        *p._coefficients, np.ascontiguousarray(theta, dtype=float),
        np.ascontiguousarray(omega, dtype=float), float(u_ddot))


def energy(p: Pendulum, theta, omega, u_dot=0.0):
    """Return the mechanical energy of the masses, kinetic plus potential.

    The potential energy is zero at the hanging rest. Evaluated with ``u_dot = 0`` this is
    the energy in the frame of the trolley, which is conserved by the undamped pendulum
    while u'' = 0 (that frame is then inertial); it decreases at the rate
    ``omega @ C @ omega`` with joint damping. With ``u_dot`` != 0 it is the energy seen
    from the rail, which the trolley changes by the work of the cable force.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    theta : array_like
        (..., N) cable angles [rad].
    omega : array_like
        (..., N) cable angular velocities [rad/s].
    u_dot : float or array_like
        (...) trolley velocity [m/s].

    Returns
    -------
    float or numpy.ndarray
        (...) energy [J].

    """
    c = p._coefficients
    lengths = np.array(p.lengths)
    theta = np.asarray(theta, dtype=float)
    omega = np.asarray(omega, dtype=float)
    vx = np.asarray(u_dot, dtype=float)[..., None] + np.cumsum(
        lengths * np.cos(theta) * omega, axis=-1)
    vy = np.cumsum(lengths * np.sin(theta) * omega, axis=-1)
    kinetic = 0.5 * np.sum(np.array(p.masses) * (vx * vx + vy * vy), axis=-1)
    potential = np.sum(c.gravity_torque * (1.0 - np.cos(theta)), axis=-1)
    total = kinetic + potential
    return float(total) if np.ndim(total) == 0 else total


def linearize(p: Pendulum):
    """Return the equations of motion linearised about the hanging rest.

    ``M0 theta'' + C0 theta' + K0 theta = b0 u''``, exact to first order in theta and
    theta'.

    Parameters
    ----------
    p : Pendulum
        The pendulum.

    Returns
    -------
    M0 : numpy.ndarray
        (N, N) mass matrix ``mu_max(i,j) l_i l_j`` [kg m^2].
    K0 : numpy.ndarray
        (N, N) diagonal stiffness ``g mu_i l_i`` [N m/rad].
    C0 : numpy.ndarray
        (N, N) joint damping matrix [N m s/rad].
    b0 : numpy.ndarray
        (N,) input vector ``-mu_i l_i`` [kg m].

    """
    c = p._coefficients
    return c.inertia.copy(), np.diag(c.gravity_torque), c.damping.copy(), -c.input_gain


def linear_modes(p: Pendulum) -> LinearModes:
    """Return the natural frequencies, mode shapes and input participation.

    Solves the generalised symmetric eigenproblem ``K0 v = omega^2 M0 v`` of
    :func:`linearize`.

    Parameters
    ----------
    p : Pendulum
        The pendulum.

    Returns
    -------
    LinearModes
        Frequencies ascending, mass-normalised shapes, participation, damping ratios.

    """
    m0, k0, c0, b0 = linearize(p)
    eigenvalues, shapes = scipy.linalg.eigh(k0, m0)
    # Eigenvector signs are arbitrary: fix them so results are reproducible.
    peak = shapes[np.argmax(np.abs(shapes), axis=0), np.arange(p.n)]
    shapes = shapes * np.sign(peak)
    omega = np.sqrt(eigenvalues)
    zeta = np.einsum('ji,jk,ki->i', shapes, c0, shapes) / (2.0 * omega)
    participation = shapes.T @ b0
    for array in (omega, zeta, shapes, participation):
        array.setflags(write=False)
    return LinearModes(omega, zeta, shapes, participation)


def step_rk4(p: Pendulum, state, u_ddot0, u_ddot1, dt, substeps=DEFAULT_SUBSTEPS):
    """Advance the state by one sample with the classical fourth-order Runge-Kutta method.

    The input is linearly interpolated from ``u_ddot0`` to ``u_ddot1`` over the step
    (pass equal values for a held input). The whole state takes ``substeps`` RK4 steps of
    ``dt / substeps``; for the trolley this is exact (to rounding), its position being a
    cubic in time under that input.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    state : array_like
        (2 + 2N,) state at the start of the step, see :func:`make_state`.
    u_ddot0 : float
        Trolley acceleration at the start of the step [m/s^2].
    u_ddot1 : float
        Trolley acceleration at the end of the step [m/s^2].
    dt : float
        Step length [s], > 0.
    substeps : int
        Number of RK4 steps, >= 1.

    Returns
    -------
    numpy.ndarray
        (2 + 2N,) state at the end of the step (a new array).

    """
    state = _checked_state(p, state)
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f'dt: must be finite and > 0 s, got {dt}')
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f'substeps: must be an integer >= 1, got {substeps}')
    return advance(p, kernels.IDEAL, state, (0.0, 0.0, float(u_ddot0)),
                   (float(u_ddot1) - float(u_ddot0)) / dt, dt, int(substeps))


def advance(p: Pendulum, drive, state, reference, jerk, dt, substeps):
    """Return the state after one step of length dt under a drive (no argument checks).

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    drive : numpy.ndarray
        (6,) drive array of :mod:`~shaped_cmd_ros.plant.kernels`.
    state : numpy.ndarray
        (2 + 2N,) float state at the start of the step.
    reference : tuple of float
        (p0, v0, a0) reference at the start of the step [m, m/s, m/s^2].
    jerk : float
        Constant rate of change of the reference acceleration over the step [m/s^3].
    dt : float
        Step length [s], > 0.
    substeps : int
        RK4 steps, >= 1.

    Returns
    -------
    numpy.ndarray
        (2 + 2N,) new state.

    """
    return kernels.rk4(*p._coefficients, drive, state, reference[0], reference[1],
                       reference[2], jerk, dt, substeps)


def simulate(p: Pendulum, t, u_ddot, state0=None, substeps=DEFAULT_SUBSTEPS) -> np.ndarray:
    """Simulate the nonlinear pendulum under a sampled trolley acceleration.

    Between samples the input is linearly interpolated, as in :func:`step_rk4`.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    t : array_like
        (K,) sample times [s], strictly increasing (not necessarily uniform).
    u_ddot : array_like
        (K,) trolley acceleration at the sample times [m/s^2].
    state0 : array_like, optional
        (2 + 2N,) state at ``t[0]``; default the trolley at rest at u = 0 and the
        pendulum hanging at rest.
    substeps : int
        RK4 steps per sample interval, >= 1.

    Returns
    -------
    numpy.ndarray
        (K, 2 + 2N) state at every sample time, see :func:`split_state`.

    """
    t = np.asarray(t, dtype=float)
    u_ddot = np.asarray(u_ddot, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f't: expected a non-empty 1-D array, got shape {t.shape}')
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0)):
        raise ValueError('t: must be finite and strictly increasing')
    if u_ddot.shape != t.shape:
        raise ValueError(f'u_ddot: expected shape {t.shape} like t, got {u_ddot.shape}')
    if not np.all(np.isfinite(u_ddot)):
        raise ValueError('u_ddot: must be finite')
    reference = np.zeros((t.size, 3))
    reference[:, 2] = u_ddot
    return run(p, kernels.IDEAL, t, reference, state0, substeps)


def run(p: Pendulum, drive, t, reference, state0, substeps) -> np.ndarray:
    """Integrate over the sample times t under a drive and a sampled reference.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    drive : numpy.ndarray
        (6,) drive array of :mod:`~shaped_cmd_ros.plant.kernels`.
    t : numpy.ndarray
        (K,) checked sample times [s].
    reference : numpy.ndarray
        (K, 3) checked reference position, velocity, acceleration at t [m, m/s, m/s^2].
    state0 : array_like or None
        State at t[0]; None for the pendulum hanging at rest, the trolley at rest at 0.
    substeps : int
        RK4 steps per interval, >= 1.

    Returns
    -------
    numpy.ndarray
        (K, 2 + 2N) states.

    """
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f'substeps: must be an integer >= 1, got {substeps}')
    states = np.empty((t.size, 2 + 2 * p.n))
    states[0] = make_state(p) if state0 is None else _checked_state(p, state0)
    kernels.simulate(*p._coefficients, drive, states, np.ascontiguousarray(reference),
                     np.diff(t), int(substeps))
    return states


def _vector(values, name) -> np.ndarray:
    try:
        array = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f'{name}: expected a sequence of numbers, got {values!r}') from None
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f'{name}: expected a number or a non-empty flat sequence of '
                         f'numbers, got {values!r}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name}: values must be finite, got {array.tolist()}')
    return array


def _checked_state(p: Pendulum, state) -> np.ndarray:
    state = np.ascontiguousarray(state, dtype=float)
    if state.shape != (2 + 2 * p.n,):
        raise ValueError(f'state: expected shape ({2 + 2 * p.n},), got {state.shape}')
    return state
