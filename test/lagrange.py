"""Euler-Lagrange residuals of the trolley pendulum from the mass positions alone.

Independent of the model's equations: the Lagrangian is written from the positions of the point
masses, and its derivatives are taken numerically (complex step in the coordinates, a
4th-order central difference in time). Used by test_pendulum.py (trolley acceleration
prescribed) and test_drive.py (trolley a coordinate pushed by a force).

Coordinates q = [x, theta_1..theta_N]: the trolley position [m] and the cable angles [rad].
"""

import numpy as np
from hypothesis import strategies as st

from shaped_cmd_ros.plant.pendulum import Pendulum


@st.composite
def pendulum_configurations(draw):
    """Draw (Pendulum, theta, omega) for the Euler-Lagrange tests.

    One to five links: random masses, lengths, gravity, joint damping, large angles and
    rates.
    """
    n = draw(st.integers(1, 5))
    floats = st.floats
    p = Pendulum(tuple(draw(st.lists(floats(0.05, 2.0), min_size=n, max_size=n))),
                 tuple(draw(st.lists(floats(0.05, 1.5), min_size=n, max_size=n))),
                 draw(floats(1.0, 20.0)),
                 tuple(draw(st.lists(floats(0.0, 0.5), min_size=n, max_size=n))))
    theta = np.array(draw(st.lists(floats(-np.pi, np.pi), min_size=n, max_size=n)))
    omega = np.array(draw(st.lists(floats(-5.0, 5.0), min_size=n, max_size=n)))
    return p, theta, omega


def lagrangian(p, trolley_mass, qdot, theta):
    """Return L = T - V for velocities qdot (..., N + 1) at angles theta (..., N).

    Complex-analytic in its arguments, for complex-step derivatives; vectorised over the
    leading axes. The trolley position does not appear: the rail is uniform.
    """
    m, lengths = np.array(p.masses), np.array(p.lengths)
    x_dot, omega = qdot[..., :1], qdot[..., 1:]
    vx = x_dot + np.cumsum(lengths * np.cos(theta) * omega, axis=-1)
    vy = np.cumsum(lengths * np.sin(theta) * omega, axis=-1)
    y = -np.cumsum(lengths * np.cos(theta), axis=-1)
    return (0.5 * trolley_mass * x_dot[..., 0] ** 2
            + np.sum(0.5 * m * (vx ** 2 + vy ** 2) - m * p.gravity * y, axis=-1))


def rayleigh(p, omega):
    """Return D = 1/2 sum c_i (omega_i - omega_{i-1})^2 with omega_0 = 0."""
    relative = np.diff(omega, axis=-1, prepend=0.0)
    return 0.5 * np.sum(np.array(p.joint_damping) * relative ** 2, axis=-1)


def complex_step_gradient(f, x, h=1e-30):
    """Return the gradient of a real-analytic f at x, exact to rounding."""
    return np.imag(f(x + 1j * h * np.eye(x.size))) / h


def residual(p, trolley_mass, theta, qdot, qddot):
    """Return (generalised force needed, scale): d/dt dL/dq' - dL/dq + dD/dq', and its scale.

    The first entry is the horizontal force on the trolley that the motion needs [N], the
    others the joint torques beyond the damping's [N m] (zero for a solution). The total
    time derivative is taken along the curve s -> (q + q' s + q'' s^2 / 2, q' + q'' s),
    whose derivatives at s = 0 are those of the motion. The scale is the largest term, or
    the weight torque when all terms nearly cancel.
    """
    theta, qdot, qddot = (np.asarray(a, dtype=float) for a in (theta, qdot, qddot))

    def momentum(s):
        th = theta + qdot[1:] * s + 0.5 * qddot[1:] * s * s
        return complex_step_gradient(lambda v: lagrangian(p, trolley_mass, v, th),
                                     qdot + qddot * s)

    # Step on the time scale of the motion, whose k-th derivative grows like rate^k.
    h = 1e-3 / max(1.0, np.abs(qdot[1:]).max(), np.sqrt(np.abs(qddot[1:]).max()))
    dp_dt = (8 * (momentum(h) - momentum(-h)) - (momentum(2 * h) - momentum(-2 * h))) / (12 * h)
    dl_dq = np.concatenate(([0.0], complex_step_gradient(
        lambda th: lagrangian(p, trolley_mass, qdot, th), theta)))
    damping = np.concatenate(([0.0], complex_step_gradient(lambda w: rayleigh(p, w),
                                                           qdot[1:])))
    torque = p.gravity * sum(p.masses) * sum(p.lengths)
    scale = max(np.max(np.abs(dp_dt) + np.abs(dl_dq) + np.abs(damping)), torque)
    return dp_dt - dl_dq + damping, scale
