"""Two axes: a multiple pendulum under an x-y trolley, as two planar pendulums.

Under a trolley that moves in x and y the cables swing in space. With the direction of
cable j written as ``e_j = (sin phi_j cos psi_j, sin psi_j, -cos phi_j cos psi_j)`` (z up;
phi_j the swing along x, psi_j across, towards y), mass k hangs at
``r_k = (u_x, u_y, 0) + sum_{j<=k} l_j e_j``. About the hanging rest the equations of
motion decouple to first order into two copies of the planar model
(:mod:`.pendulum`, Eq. 22), one in the phi driven by u_x'' and one in the psi driven by
u_y'':

* the inertia terms that couple a phi to a psi are ``l_j l_k de_j/dphi_j . de_k/dpsi_k
  = l_j l_k cos(psi_j) sin(psi_k) sin(phi_j - phi_k)`` (zero for j = k): of second order
  in the angles;
* the potential ``-g sum mu_j l_j cos(phi_j) cos(psi_j)`` couples them through
  ``sin(phi_j) sin(psi_j)`` in its mixed second derivatives: second order too;
* at rest x moves only the phi and y only the psi (de/dphi = x, de/dpsi = y there).

So each coupling term of the equations is of third order in the angles, their rates and
accelerations, and two planar pendulums, one per axis, are the two-axis plant to first
order (they keep each axis's own nonlinear terms). ``test_xy.py`` linearises the spherical
model numerically from the mass positions alone and checks both claims.

:class:`Gantry` is the plant node's model: the planar plant (pendulum and trolley drive,
:class:`~.drive.Plant`) on each axis of a trolley of one axis (x) or two (x, y), each axis
stepped with its own reference, and the ``joint_states`` layout of its states.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..config import AXES
from .drive import Plant
from .pendulum import DEFAULT_SUBSTEPS, Pendulum, make_state, simulate, split_state


def simulate_xy(p: Pendulum, t, u_ddot_x, u_ddot_y, states0=(None, None),
                substeps=DEFAULT_SUBSTEPS):
    """Simulate the two-axis plant as two planar pendulums (exact to first order).

    Parameters
    ----------
    p : Pendulum
        The pendulum (the same in both planes).
    t : array_like
        (K,) sample times [s], strictly increasing.
    u_ddot_x, u_ddot_y : array_like
        (K,) trolley accelerations along x and y [m/s^2] at the sample times.
    states0 : tuple
        The initial planar states (see :func:`.pendulum.make_state`) of x and y; None
        for the trolley at 0 and the pendulum at rest.
    substeps : int
        RK4 steps per sample interval.

    Returns
    -------
    tuple of numpy.ndarray
        The (K, 2 + 2N) planar states of x (trolley u_x and angles phi) and of y (u_y
        and psi).

    """
    return (simulate(p, t, u_ddot_x, states0[0], substeps),
            simulate(p, t, u_ddot_y, states0[1], substeps))


def load_position(p: Pendulum, states_x, states_y) -> np.ndarray:
    """Return the horizontal position (x, y) [m] of the lowest mass, to first order.

    Each axis's trolley position plus ``sum_j l_j sin(angle_j)`` of its plane.
    """
    lengths = np.array(p.lengths)
    out = []
    for states in (states_x, states_y):
        u, _, angles, _ = split_state(p, states)
        out.append(u + np.sin(angles) @ lengths)
    return np.stack(out, axis=-1)


def joint_names(n: int, axes: int) -> list[str]:
    """Return the ``joint_states`` names of N cables under a trolley of 1 or 2 axes.

    One axis: ``trolley``, ``theta_1`` ... ``theta_N``. Two: ``trolley_x``,
    ``trolley_y``, ``theta_x_1`` ... ``theta_x_N`` (the swings phi in the x-z plane,
    positive towards +x), ``theta_y_1`` ... ``theta_y_N`` (psi, in the y-z plane); top
    to bottom.
    """
    if axes == 1:
        return ['trolley'] + [f'theta_{i}' for i in range(1, n + 1)]
    return ([f'trolley_{a}' for a in AXES[:axes]]
            + [f'theta_{a}_{i}' for a in AXES[:axes] for i in range(1, n + 1)])


@dataclass(frozen=True)
class Gantry:
    """A planar plant on each trolley axis: one (x), or two (x, y) to first order.

    The same pendulum and the same drive on every axis (a real gantry's bridge and
    trolley differ in mass and servo: a limitation). States are ``(axes, 2 + 2N)``, one
    planar state ``[u, u', theta, theta']`` per axis (see
    :func:`~.pendulum.split_state`).

    Parameters
    ----------
    plant : Plant
        The pendulum with its trolley drive, on each axis.
    axes : int
        1 or 2.

    """

    plant: Plant
    axes: int = 1

    def __post_init__(self):
        if self.axes not in (1, 2):
            raise ValueError(f'axes: expected 1 or 2, got {self.axes!r}')

    def rest(self, positions) -> np.ndarray:
        """Return the states at rest, the trolley at ``positions`` (one per axis) [m]."""
        if len(positions) != self.axes:
            raise ValueError(f'positions: expected {self.axes}, got {list(positions)}')
        return np.stack([make_state(self.plant.pendulum, u=u) for u in positions])

    def step(self, states, references, dt: float) -> np.ndarray:
        """Return the states after dt [s], each axis under its own reference.

        ``references`` holds one :class:`~.drive.Reference` per axis, at the start of the
        step; see :meth:`~.drive.Plant.step` (no argument checks: the hot path).
        """
        out = np.empty_like(states)
        for i, reference in enumerate(references):
            out[i] = self.plant.step(states[i], reference, dt)
        return out

    @cached_property
    def names(self) -> list[str]:
        """Return the ``joint_states`` names (:func:`joint_names`)."""
        return joint_names(self.plant.pendulum.n, self.axes)

    @cached_property
    def _layout(self) -> tuple[np.ndarray, np.ndarray]:
        # Indices into the flattened states: the trolleys first, then each axis's angles.
        n, size = self.plant.pendulum.n, 2 + 2 * self.plant.pendulum.n
        base = size * np.arange(self.axes)
        positions = np.concatenate([base, (base[:, None] + 2 + np.arange(n)).ravel()])
        velocities = np.concatenate([base + 1, (base[:, None] + 2 + n + np.arange(n)).ravel()])
        return positions, velocities

    def joint_state(self, states) -> tuple[list, list]:
        """Return the ``joint_states`` position [m, rad] and velocity lists of the states.

        In the order of :attr:`names`.
        """
        flat = np.asarray(states).ravel()
        positions, velocities = self._layout
        return flat[positions].tolist(), flat[velocities].tolist()

    def states_of(self, position, velocity) -> np.ndarray:
        """Return the states of recorded ``joint_states``: the inverse of :meth:`joint_state`.

        Parameters
        ----------
        position, velocity : array_like
            (K, len(names)) positions [m, rad] and velocities [m/s, rad/s] in the order
            of :attr:`names`.

        Returns
        -------
        numpy.ndarray
            (K, axes, 2 + 2N): one planar state per record and axis.

        """
        position, velocity = np.atleast_2d(position), np.atleast_2d(velocity)
        size = len(self.names)
        if position.shape[1:] != (size,) or velocity.shape != position.shape:
            raise ValueError(f'states_of: expected (K, {size}) positions and velocities, got '
                             f'{position.shape} and {velocity.shape}')
        indices = self._layout
        flat = np.empty((len(position), 2 * size))
        flat[:, indices[0]] = position
        flat[:, indices[1]] = velocity
        return flat.reshape(len(position), self.axes, -1)

