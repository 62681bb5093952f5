"""Compiled core of the plant: equations of motion and RK4 step, one formulation for all.

The trolley pendulum has the generalised coordinates ``[x, theta_1..theta_N]``; its
equations of motion (derived in :mod:`shaped_cmd_ros.plant.pendulum` for the angles and in
:mod:`shaped_cmd_ros.plant.drive` for the trolley row) are assembled here once:

* angle rows: ``M(theta) theta'' = r(theta, theta') - b(theta) x''`` with
  ``M_ij = mu_max(i,j) l_i l_j cos(theta_i - theta_j)``, ``b_i = mu_i l_i cos(theta_i)``;
* trolley row (servo drive only): ``m_total x'' + b . theta'' = F + s`` with
  ``s = sum_i mu_i l_i sin(theta_i) theta_i'^2``.

With the ideal drive x'' is the prescribed acceleration and one solve with M gives
theta''. With the servo drive, F comes from the loop and x'' is eliminated by the Schur
complement of M in the full mass matrix: with ``y_r = M^-1 r`` and ``y_b = M^-1 b``,
``x'' = (F + s - b . y_r) / (m_total - b . y_b)`` and ``theta'' = y_r - x'' y_b``. The
denominator is the trolley's effective mass, >= its own mass > 0, so the elimination is
well-conditioned; M is symmetric positive definite, so a Cholesky factorisation (stable
without pivoting, half the work of LU) serves both right-hand sides.

Every function is compiled by numba (``cache=True``: compiled once per machine, not per
process). With the environment variable ``NUMBA_DISABLE_JIT=1`` the same source runs in
the interpreter: that is the reference path of the tests and the baseline of the bench.

The drive is a float array ``drive = [trolley_mass, total_mass, kp, kd, kff, max_force]``
(see :data:`IDEAL`); trolley_mass 0 selects the ideal drive, whose other entries are unused.
The reference over a step of length h is the cubic ``p(s) = p0 + v0 s + a0 s^2/2 +
j s^3/6`` for 0 <= s <= h, with its derivatives v(s) and a(s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Drive array of the ideal drive: the trolley acceleration is the reference's.
IDEAL = np.zeros(6)
IDEAL.setflags(write=False)


@njit(cache=True)
def _assemble(inertia, gravity_torque, gain, damping, theta, omega, mass, r, b):
    # cos(theta_j - theta_i) and sin(theta_j - theta_i) from the N sines and cosines by
    # the angle-difference identities: N instead of N^2 transcendental calls.
    n = theta.size
    sin = np.sin(theta)
    cos = np.cos(theta)
    for i in range(n):
        total = -gravity_torque[i] * sin[i]
        for j in range(n):
            mass[i, j] = inertia[i, j] * (cos[i] * cos[j] + sin[i] * sin[j])
            total += (inertia[i, j] * (sin[j] * cos[i] - cos[j] * sin[i]) * omega[j] * omega[j]
                      - damping[i, j] * omega[j])
        r[i] = total
        b[i] = gain[i] * cos[i]


@njit(cache=True)
def assemble(inertia, gravity_torque, gain, damping, theta, omega):
    """Return M(theta) [kg m^2], r(theta, theta') [N m] and b(theta) [kg m] of the angle rows."""
    n = theta.size
    mass = np.empty((n, n))
    r = np.empty(n)
    b = np.empty(n)
    _assemble(inertia, gravity_torque, gain, damping, theta, omega, mass, r, b)
    return mass, r, b


@njit(cache=True)
def _cholesky(a):
    # In place: the lower triangle of a becomes L with a = L L^T.
    n = a.shape[0]
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d


@njit(cache=True)
def _cholesky_solve(lower, x):
    # In place: x becomes (L L^T)^-1 x.
    n = x.size
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= lower[i, k] * x[k]
        x[i] = s / lower[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= lower[k, i] * x[k]
        x[i] = s / lower[i, i]


@njit(cache=True)
def prescribed_accelerations(inertia, gravity_torque, gain, damping, theta, omega, x_ddot):
    """Return theta'' [rad/s^2] for a prescribed trolley acceleration x_ddot [m/s^2]."""
    n = theta.size
    mass = np.empty((n, n))
    r = np.empty(n)
    b = np.empty(n)
    _assemble(inertia, gravity_torque, gain, damping, theta, omega, mass, r, b)
    _cholesky(mass)
    r -= b * x_ddot
    _cholesky_solve(mass, r)
    return r


@njit(cache=True)
def forced_accelerations(inertia, gravity_torque, gain, damping, total_mass, theta, omega,
                         force, theta_ddot):
    """Return x'' [m/s^2] under the trolley force [N]; write theta'' into theta_ddot."""
    n = theta.size
    mass = np.empty((n, n))
    b = np.empty(n)
    _assemble(inertia, gravity_torque, gain, damping, theta, omega, mass, theta_ddot, b)
    _cholesky(mass)
    y_b = b.copy()
    _cholesky_solve(mass, theta_ddot)
    _cholesky_solve(mass, y_b)
    s = 0.0
    for i in range(n):
        s += gain[i] * math.sin(theta[i]) * omega[i] * omega[i]
    x_ddot = (force + s - np.dot(b, theta_ddot)) / (total_mass - np.dot(b, y_b))
    theta_ddot -= x_ddot * y_b
    return x_ddot


@njit(cache=True)
def servo_force(drive, x, x_dot, p_ref, v_ref, a_ref):
    """Return the drive force [N]: feedforward plus PD on the reference, clipped."""
    force = drive[4] * a_ref + drive[2] * (p_ref - x) + drive[3] * (v_ref - x_dot)
    limit = drive[5]
    if limit > 0.0:
        force = min(max(force, -limit), limit)
    return force


@njit(cache=True)
def derivative(inertia, gravity_torque, gain, damping, drive, state, p_ref, v_ref, a_ref):
    """Return the time derivative of ``[x, x', theta, theta']`` under the drive."""
    n = gain.size
    out = np.empty_like(state)
    theta = state[2:2 + n]
    omega = state[2 + n:]
    out[0] = state[1]
    out[2:2 + n] = omega
    if drive[0] == 0.0:
        out[1] = a_ref
        out[2 + n:] = prescribed_accelerations(inertia, gravity_torque, gain, damping, theta,
                                               omega, a_ref)
    else:
        force = servo_force(drive, state[0], state[1], p_ref, v_ref, a_ref)
        theta_ddot = np.empty(n)
        out[1] = forced_accelerations(inertia, gravity_torque, gain, damping, drive[1], theta,
                                      omega, force, theta_ddot)
        out[2 + n:] = theta_ddot
    return out


@njit(cache=True)
def _derivative_at(inertia, gravity_torque, gain, damping, drive, state, p0, v0, a0, jerk, s):
    p_ref = p0 + s * (v0 + s * (0.5 * a0 + s * jerk / 6.0))
    v_ref = v0 + s * (a0 + 0.5 * s * jerk)
    return derivative(inertia, gravity_torque, gain, damping, drive, state, p_ref, v_ref,
                      a0 + jerk * s)


@njit(cache=True)
def rk4(inertia, gravity_torque, gain, damping, drive, state, p0, v0, a0, jerk, dt, substeps):
    """Return the state after dt [s]: ``substeps`` classical RK4 steps of the full state."""
    h = dt / substeps
    y = state.copy()
    for k in range(substeps):
        s = k * h
        k1 = _derivative_at(inertia, gravity_torque, gain, damping, drive, y, p0, v0, a0,
                            jerk, s)
        k2 = _derivative_at(inertia, gravity_torque, gain, damping, drive, y + 0.5 * h * k1,
                            p0, v0, a0, jerk, s + 0.5 * h)
        k3 = _derivative_at(inertia, gravity_torque, gain, damping, drive, y + 0.5 * h * k2,
                            p0, v0, a0, jerk, s + 0.5 * h)
        k4 = _derivative_at(inertia, gravity_torque, gain, damping, drive, y + h * k3,
                            p0, v0, a0, jerk, s + h)
        y = y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return y


@njit(cache=True)
def simulate(inertia, gravity_torque, gain, damping, drive, states, reference, dts, substeps):
    """Fill states[1:] from states[0] under the sampled reference (K, 3): p, v, a.

    Over each interval the reference starts from its sample and its acceleration is
    linear to the next sample.
    """
    for k in range(dts.size):
        jerk = (reference[k + 1, 2] - reference[k, 2]) / dts[k]
        states[k + 1] = rk4(inertia, gravity_torque, gain, damping, drive, states[k],
                            reference[k, 0], reference[k, 1], reference[k, 2], jerk, dts[k],
                            substeps)
