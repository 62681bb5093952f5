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
"""

from __future__ import annotations

import numpy as np

from .pendulum import DEFAULT_SUBSTEPS, Pendulum, simulate, split_state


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
