"""Trolley drives: the ideal drive and a servo drive with the payload's reaction.

The pendulum of :mod:`~shaped_cmd_ros.plant.pendulum` follows a prescribed trolley
acceleration. A :class:`Plant` puts a drive in front of it that takes a reference (setpoint)
``(p_ref, v_ref, a_ref)``:

:class:`IdealDrive`
    The trolley's acceleration is a_ref, and before every step its position and velocity
    are set to p_ref and v_ref. The angle equations contain the trolley's acceleration
    only, never its position or velocity (see the pendulum module), so this keeps the
    trolley on the setpoint without touching the swing: no drift after a stall or a lost
    setpoint, and a move ends exactly where its setpoints do.
:class:`Servo`
    The trolley is a mass m_t on the rail, a generalised coordinate x, pushed by the force
    ``F = clip(k_ff a_ref + K_p (p_ref - x) + K_d (v_ref - x'), +-F_max)``. The loop ends
    every move at the goal by construction (it has no integrator to wind up).

Coupled model
    With the masses at ``x_k = x + sum_{i<=k} l_i sin(theta_i)``, ``y_k = -sum_{i<=k} l_i
    cos(theta_i)`` and mu_i = sum_{p>=i} m_p::

        T = 1/2 m_tot x'^2 + x' sum_i mu_i l_i cos(theta_i) theta_i'
            + 1/2 sum_ij mu_max(i,j) l_i l_j cos(theta_i - theta_j) theta_i' theta_j',
        V = -g sum_i mu_i l_i cos(theta_i),     m_tot = m_t + sum_k m_k.

    The angle rows of Lagrange's equations are those of the pendulum module with u = x.
    The trolley row, d/dt dL/dx' - dL/dx = F (joint damping exerts no generalised force
    on x: the Rayleigh function does not contain x'), is::

        m_tot x'' + sum_i mu_i l_i (cos(theta_i) theta_i'' - sin(theta_i) theta_i'^2) = F,

    the payload's reaction on the trolley. :mod:`~shaped_cmd_ros.plant.kernels` solves
    both together by a Schur complement; test_drive.py checks the result against
    Euler-Lagrange residuals computed from the mass positions alone.

Gain rule
    The gains are tuned on the rigid total mass m_tot (the payload moving with the
    trolley, as it does below the swing frequency): ``K_p = m_tot w_b^2``, ``K_d =
    2 zeta_d w_b m_tot`` and, with feedforward, ``k_ff = m_tot``, so the rigid plant
    tracks with the poles of ``s^2 + 2 zeta_d w_b s + w_b^2``. Above the swing frequency
    the payload hangs back and the loop sees the trolley alone, where the same gains give
    a bandwidth sqrt(m_tot / m_t) times w_b. Feedforward moves no pole; it changes how
    much of each mode a move excites (the share of :meth:`Plant.modes`).

Linear closed loop
    About the hanging rest, in q = [x, theta]: ``M_c q'' + C_c q' + K_c q = e_x (K_p p_ref
    + K_d v_ref + k_ff a_ref)`` with ``M_c = [[m_tot, g^T], [g, M0]]``, ``g_i = mu_i l_i``,
    ``K_c = diag(K_p, K0)`` and ``C_c = diag(K_d, C0)``; see :meth:`Plant.linearize`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.linalg

from . import kernels
from .pendulum import DEFAULT_SUBSTEPS, Pendulum, advance, linearize, make_state, run

#: Eigenvalues smaller than this [1/s] are the rigid trolley of the ideal drive, not modes.
RIGID = 1e-9


class Reference(NamedTuple):
    """A setpoint: reference position [m], velocity [m/s] and acceleration [m/s^2]."""

    position: float
    velocity: float
    acceleration: float

    def advanced(self, dt: float) -> Reference:
        """Return the setpoint extrapolated by dt [s] (either sign) at its acceleration."""
        a = self.acceleration
        return Reference(self.position + dt * (self.velocity + 0.5 * a * dt),
                         self.velocity + a * dt, a)


class ServoGains(NamedTuple):
    """Gains of the servo loop: K_p [N/m], K_d [N s/m], k_ff [kg], F_max [N] (inf: none)."""

    kp: float
    kd: float
    kff: float
    max_force: float


@dataclass(frozen=True)
class IdealDrive:
    """The trolley follows the setpoint exactly: acceleration, velocity and position."""

    def describe(self, p: Pendulum) -> str:
        """Return a one-line description for logs and tables."""
        return 'ideal drive (trolley on the setpoint)'


@dataclass(frozen=True)
class Servo:
    """A position/velocity loop pushing a trolley of mass ``trolley_mass`` on the rail.

    Parameters
    ----------
    trolley_mass : float
        m_t [kg], finite and > 0.
    bandwidth : float
        w_b [rad/s] of the loop on the rigid total mass, finite and > 0.
    damping : float
        zeta_d [-] of the loop on the rigid total mass, finite and > 0.
    feedforward : bool
        Whether the setpoint's acceleration is fed forward (k_ff = m_tot).
    max_force : float
        Force limit [N], finite and >= 0; 0 means none.

    Raises
    ------
    ValueError
        With a message naming the offending field.

    """

    trolley_mass: float
    bandwidth: float
    damping: float = 0.7
    feedforward: bool = True
    max_force: float = 0.0

    def __post_init__(self):
        for name, low, strict in (('trolley_mass', 0.0, True), ('bandwidth', 0.0, True),
                                  ('damping', 0.0, True), ('max_force', 0.0, False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not np.isfinite(value) or value < low or (strict and value == low):
                raise ValueError(f"{name}: must be finite and {'>' if strict else '>='} "
                                 f'{low:g}, got {value!r}')
            object.__setattr__(self, name, float(value))
        if not isinstance(self.feedforward, bool):
            raise ValueError(f'feedforward: expected true or false, got {self.feedforward!r}')

    def gains(self, p: Pendulum) -> ServoGains:
        """Return the gains of the rule in the module docstring for the pendulum p."""
        total = self.trolley_mass + sum(p.masses)
        w = self.bandwidth
        return ServoGains(total * w * w, 2.0 * self.damping * w * total,
                          total if self.feedforward else 0.0,
                          self.max_force if self.max_force > 0.0 else np.inf)

    def describe(self, p: Pendulum) -> str:
        """Return a one-line description for logs and tables."""
        g = self.gains(p)
        limit = f'{self.max_force:g} N' if self.max_force > 0.0 else 'none'
        return (f'servo drive: trolley {self.trolley_mass:g} kg, bandwidth {self.bandwidth:g}'
                f' rad/s, damping {self.damping:g}, feedforward '
                f"{'on' if self.feedforward else 'off'}, force limit {limit}; gains on "
                f'{self.trolley_mass + sum(p.masses):g} kg: Kp {g.kp:.4g} N/m, '
                f'Kd {g.kd:.4g} N s/m')


class ClosedLoopModes(NamedTuple):
    """Modes of the linearised closed loop, ascending in frequency.

    Attributes
    ----------
    omega : numpy.ndarray
        Natural frequencies |lambda| [rad/s].
    zeta : numpy.ndarray
        Damping ratios -Re(lambda) / |lambda| [-]; 1 for a real pole.
    oscillatory : numpy.ndarray
        True for a complex pair (a vibration mode), False for a real pole (a decay).
    share : numpy.ndarray
        Each vibration mode's part of the swing (the lowest mass relative to the
        trolley, ``sum_i l_i theta_i``) after a unit velocity step of the setpoint (an
        impulse of a_ref): its initial amplitude, twice the magnitude of its residue, over
        the sum of all vibration modes' (so they sum to 1); 0 for a real pole, whose
        residues partly cancel each other and are no vibration.

    """

    omega: np.ndarray
    zeta: np.ndarray
    oscillatory: np.ndarray
    share: np.ndarray


@dataclass(frozen=True)
class Plant:
    """A pendulum with its trolley drive.

    Parameters
    ----------
    pendulum : Pendulum
        The pendulum.
    drive : IdealDrive or Servo
        The trolley drive.

    """

    pendulum: Pendulum
    drive: IdealDrive | Servo = IdealDrive()

    @property
    def ideal(self) -> bool:
        """Return True for the ideal drive."""
        return isinstance(self.drive, IdealDrive)

    @cached_property
    def _drive_array(self) -> np.ndarray:
        if self.ideal:
            return kernels.IDEAL
        g = self.drive.gains(self.pendulum)
        array = np.array([self.drive.trolley_mass,
                          self.drive.trolley_mass + sum(self.pendulum.masses),
                          g.kp, g.kd, g.kff, 0.0 if np.isinf(g.max_force) else g.max_force])
        array.setflags(write=False)
        return array

    def step(self, state, reference: Reference, dt: float,
             substeps: int = DEFAULT_SUBSTEPS) -> np.ndarray:
        """Return the state after dt [s] with the reference extrapolated from its start.

        The reference's acceleration is held over the step (its position and velocity
        follow from it, see :meth:`Reference.advanced`). No argument checks: the hot path
        of the plant node.

        Parameters
        ----------
        state : numpy.ndarray
            (2 + 2N,) float state ``[x, x', theta, theta']`` at the start of the step.
        reference : Reference
            The setpoint at the start of the step.
        dt : float
            Step length [s], > 0.
        substeps : int
            RK4 steps, >= 1.

        Returns
        -------
        numpy.ndarray
            (2 + 2N,) new state.

        """
        if self.ideal:
            state = state.copy()
            state[0] = reference.position
            state[1] = reference.velocity
        return advance(self.pendulum, self._drive_array, state, reference, 0.0, dt, substeps)

    def derivative(self, state, reference: Reference) -> np.ndarray:
        """Return d/dt of the state under the drive at the given setpoint (the RHS).

        With the ideal drive the trolley's acceleration is the setpoint's; its position
        and velocity are the state's (the step sets them to the setpoint's).
        """
        state = np.ascontiguousarray(state, dtype=float)
        return kernels.derivative(*self.pendulum._coefficients, self._drive_array, state,
                                  *map(float, reference))

    def simulate(self, t, position, velocity, acceleration, state0=None,
                 substeps: int = DEFAULT_SUBSTEPS) -> np.ndarray:
        """Simulate the plant under a sampled setpoint.

        Between samples the setpoint's acceleration is linear and its position and
        velocity follow from the sample at the start of the interval. With the ideal
        drive the trolley is put on the sampled position and velocity at every sample.

        Parameters
        ----------
        t : array_like
            (K,) sample times [s], strictly increasing.
        position, velocity, acceleration : array_like
            (K,) setpoint at t [m, m/s, m/s^2].
        state0 : array_like, optional
            (2 + 2N,) state at t[0]; default the pendulum hanging at rest under a trolley
            on the first setpoint.
        substeps : int
            RK4 steps per sample interval, >= 1.

        Returns
        -------
        numpy.ndarray
            (K, 2 + 2N) states, see :func:`~shaped_cmd_ros.plant.pendulum.split_state`.

        """
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size == 0 or not (np.all(np.isfinite(t))
                                               and np.all(np.diff(t) > 0.0)):
            raise ValueError('t: expected a non-empty 1-D array, finite, strictly increasing')
        reference = np.column_stack(np.broadcast_arrays(
            *(np.asarray(x, dtype=float) for x in (position, velocity, acceleration))))
        if reference.shape != (t.size, 3) or not np.all(np.isfinite(reference)):
            raise ValueError(f'setpoint: expected finite position, velocity and acceleration '
                             f'of shape {t.shape} like t')
        if state0 is None:
            state0 = make_state(self.pendulum, u=reference[0, 0], u_dot=reference[0, 1])
        states = run(self.pendulum, self._drive_array, t, reference, state0, substeps)
        if self.ideal:
            states[:, :2] = reference[:, :2]
        return states

    def linearize(self):
        """Return the closed loop linearised about the hanging rest.

        ``z' = A z + B r`` with z = [x, x', theta, theta'] and r = (p_ref, v_ref, a_ref).

        Returns
        -------
        A : numpy.ndarray
            (2 + 2N, 2 + 2N) state matrix [1/s, 1/s^2].
        B : numpy.ndarray
            (2 + 2N, 3) input matrix.

        """
        p = self.pendulum
        n = p.n
        m0, k0, c0, b0 = linearize(p)
        size = n + 1
        a = np.zeros((2 * size, 2 * size))
        b = np.zeros((2 * size, 3))
        a[:size, size:] = np.eye(size)
        if self.ideal:
            # x'' = a_ref; M0 theta'' + C0 theta' + K0 theta = b0 a_ref.
            a[size + 1:, 1:size] = -np.linalg.solve(m0, k0)
            a[size + 1:, size + 1:] = -np.linalg.solve(m0, c0)
            b[size, 2] = 1.0
            b[size + 1:, 2] = np.linalg.solve(m0, b0)
        else:
            g = self.drive.gains(p)
            mass = np.zeros((size, size))
            mass[0, 0] = self.drive.trolley_mass + sum(p.masses)
            mass[0, 1:] = mass[1:, 0] = -b0  # mu_i l_i
            mass[1:, 1:] = m0
            stiffness = scipy.linalg.block_diag(g.kp, k0)
            damping = scipy.linalg.block_diag(g.kd, c0)
            a[size:, :size] = -np.linalg.solve(mass, stiffness)
            a[size:, size:] = -np.linalg.solve(mass, damping)
            b[size:, :] = np.linalg.solve(mass, np.eye(size)[:, :1] * [g.kp, g.kd, g.kff])
        # From [q, q'] with q = [x, theta] to the state's order [x, x', theta, theta'].
        order = np.concatenate(([0, size], np.arange(1, size), np.arange(size + 1, 2 * size)))
        return a[np.ix_(order, order)], b[order]

    def modes(self) -> ClosedLoopModes:
        """Return the modes of the linearised closed loop and their share of the swing.

        Eigenvalues at zero (the ideal drive's rigid trolley) are left out. Conjugate
        pairs appear once.
        """
        a, b = self.linearize()
        n = self.pendulum.n
        eigenvalues, left, right = scipy.linalg.eig(a, left=True, right=True)
        keep = (np.abs(eigenvalues) > RIGID) & (eigenvalues.imag >= 0.0)
        lam, left, right = eigenvalues[keep], left[:, keep], right[:, keep]
        # The swing sum_i l_i theta_i, and its response to p_ref = 1/s^2, v_ref = 1/s,
        # a_ref = 1 (a unit velocity step of the setpoint): residue at each pole.
        c = np.concatenate(([0.0, 0.0], self.pendulum.lengths, np.zeros(n)))
        forcing = b[:, :1] / lam ** 2 + b[:, 1:2] / lam + b[:, 2:]
        residue = (c @ right) * np.einsum('ik,ik->k', left.conj(), forcing) / np.einsum(
            'ik,ik->k', left.conj(), right)
        oscillatory = lam.imag > RIGID
        amplitude = np.where(oscillatory, 2.0 * np.abs(residue), 0.0)
        omega = np.abs(lam)
        order = np.argsort(omega)
        return ClosedLoopModes(omega[order], -lam.real[order] / omega[order],
                               oscillatory[order], amplitude[order] / amplitude.sum())


def coupled_accelerations(p: Pendulum, trolley_mass: float, theta, omega, force: float):
    """Return the accelerations of the coupled trolley and pendulum under a force.

    Parameters
    ----------
    p : Pendulum
        The pendulum.
    trolley_mass : float
        m_t [kg], > 0.
    theta, omega : array_like
        (N,) cable angles [rad] and angular velocities [rad/s].
    force : float
        Horizontal force on the trolley [N].

    Returns
    -------
    x_ddot : float
        Trolley acceleration [m/s^2].
    theta_ddot : numpy.ndarray
        (N,) angular accelerations [rad/s^2].

    """
    theta_ddot = np.empty(p.n)
    x_ddot = kernels.forced_accelerations(
        *p._coefficients, trolley_mass + sum(p.masses),
        np.ascontiguousarray(theta, dtype=float), np.ascontiguousarray(omega, dtype=float),
        float(force), theta_ddot)
    return x_ddot, theta_ddot


def format_modes(plant: Plant) -> str:
    """Return the design-style table of the plant's modes, with the ideal drive's beside.

    Parameters
    ----------
    plant : Plant
        The plant.

    Returns
    -------
    str
        Lines: the drive, a header, one row per mode (frequency [rad/s] and [Hz], period
        [s], damping ratio, share [%]; a real pole shows its rate [1/s] and no period or
        share), then the same for the ideal drive if the plant has another.

    """
    sections = [plant] if plant.ideal else [plant, Plant(plant.pendulum)]
    lines = []
    for item in sections:
        modes = item.modes()
        lines.append(item.drive.describe(item.pendulum))
        lines.append(f'{"mode":>4}  {"omega [rad/s]":>13}  {"f [Hz]":>8}  {"period [s]":>10}'
                     f'  {"zeta":>8}  {"share [%]":>9}')
        for k, (w, z, oscillatory, s) in enumerate(zip(*modes, strict=True), start=1):
            if oscillatory:
                z = 0.0 if abs(z) < 5e-5 else z  # no "-0.0000" from a rounding of 1e-17
                lines.append(f'{k:>4}  {w:>13.5g}  {w / (2 * np.pi):>8.4g}  '
                             f'{2 * np.pi / w:>10.4g}  {z:>8.4f}  {100 * s:>9.2f}')
            else:
                lines.append(f'{k:>4}  {w:>13.5g}  {"-":>8}  {"-":>10}  {"real":>8}  '
                             f'{"-":>9}')
        lines.append('')
    return '\n'.join(lines[:-1])


def plant_from_config(cfg) -> Plant:
    """Return the plant of a validated :class:`~shaped_cmd_ros.config.PlantConfig`."""
    pendulum = Pendulum(cfg.masses, cfg.lengths, cfg.gravity, cfg.joint_damping)
    if cfg.drive == 'ideal':
        return Plant(pendulum)
    return Plant(pendulum, Servo(cfg.trolley_mass, cfg.drive_bandwidth, cfg.drive_damping,
                                 cfg.drive_feedforward, cfg.max_force))
