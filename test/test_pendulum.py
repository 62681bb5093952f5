"""Tests of the trolley pendulum model: modes, equations of motion, integrator accuracy."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lagrange import pendulum_configurations, residual
from scipy.integrate import solve_ivp

from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.plant.pendulum import (
    DEFAULT_SUBSTEPS,
    Pendulum,
    accelerations,
    energy,
    linear_modes,
    linearize,
    make_state,
    mass_matrix,
    simulate,
    split_state,
    step_rk4,
)

# Table 1 of Alshaya and Alhazza 2022: the quintuple pendulum rig.
RIG = Pendulum(masses=(0.21, 0.11, 0.21, 0.11, 0.11), lengths=(0.15, 0.15, 0.10, 0.10, 0.10))
DT = 1e-3  # the 1 kHz sample period of the plant node [s]


def sine_input(t):
    """Return the smooth test input: three cycles of a 1 Hz, 0.9 m/s^2 sine [m/s^2]."""
    return 0.9 * np.sin(2.0 * np.pi * t)


def reference(p, t, u_ddot, state0, t_span):
    """Integrate the nonlinear model with DOP853 at rtol = atol = 1e-12."""
    n = p.n

    def rhs(time, y):
        a = u_ddot(time)
        return np.concatenate(([y[1], a], y[2 + n:], accelerations(p, y[2:2 + n], y[2 + n:], a)))

    sol = solve_ivp(rhs, t_span, state0, method='DOP853', rtol=1e-12, atol=1e-12, t_eval=t)
    assert sol.success
    return sol.y.T


# --- parameters -------------------------------------------------------------------------

def test_damping_broadcasts_and_fields_are_tuples():
    p = Pendulum([1, 2], [0.5, 0.25], joint_damping=[0.1])
    assert p.joint_damping == (0.1, 0.1)
    assert p.masses == (1.0, 2.0) and p.lengths == (0.5, 0.25) and p.n == 2
    assert p == Pendulum((1.0, 2.0), (0.5, 0.25), 9.81, (0.1, 0.1))
    assert hash(p) == hash(Pendulum((1.0, 2.0), (0.5, 0.25), 9.81, (0.1, 0.1)))
    assert Pendulum(0.5, 0.2).masses == (0.5,)


@pytest.mark.parametrize('kwargs, field', [
    ({'masses': (1.0, 0.0), 'lengths': (1.0, 1.0)}, 'masses'),
    ({'masses': (1.0, np.nan), 'lengths': (1.0, 1.0)}, 'masses'),
    ({'masses': (), 'lengths': ()}, 'masses'),
    ({'masses': ((1.0,),), 'lengths': (1.0,)}, 'masses'),
    ({'masses': ('a',), 'lengths': (1.0,)}, 'masses'),
    ({'masses': (1.0,), 'lengths': (-1.0,)}, 'lengths'),
    ({'masses': (1.0,), 'lengths': (np.inf,)}, 'lengths'),
    ({'masses': (1.0, 1.0), 'lengths': (1.0,)}, 'lengths'),
    ({'masses': (1.0,), 'lengths': (1.0,), 'gravity': 0.0}, 'gravity'),
    ({'masses': (1.0,), 'lengths': (1.0,), 'gravity': np.nan}, 'gravity'),
    ({'masses': (1.0,), 'lengths': (1.0,), 'joint_damping': (-0.1,)}, 'joint_damping'),
    ({'masses': (1.0,) * 3, 'lengths': (1.0,) * 3, 'joint_damping': (0.1, 0.1)},
     'joint_damping'),
])
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Pendulum(**kwargs)


def test_state_helpers_round_trip():
    state = make_state(RIG, u=1.0, u_dot=2.0, theta=np.arange(5.0), omega=-3.0)
    u, u_dot, theta, omega = split_state(RIG, state)
    assert (u, u_dot) == (1.0, 2.0)
    np.testing.assert_array_equal(theta, np.arange(5.0))
    np.testing.assert_array_equal(omega, np.full(5, -3.0))
    with pytest.raises(ValueError, match='state'):
        split_state(RIG, np.zeros(11))


# --- linear modes -----------------------------------------------------------------------

def test_rig_frequencies_match_the_paper():
    # The paper quotes 3 significant figures: 4.71, 10.3, 17.4, 20.9, 30.6 rad/s.
    omega = linear_modes(RIG).omega
    assert [float(f'{w:.3g}') for w in omega] == [4.71, 10.3, 17.4, 20.9, 30.6]


def test_single_pendulum_frequency():
    modes = linear_modes(Pendulum((0.7,), (0.42,), gravity=9.81))
    np.testing.assert_allclose(modes.omega, [np.sqrt(9.81 / 0.42)], rtol=1e-14)


@pytest.mark.parametrize('m1, m2, l1, l2', [(1.0, 1.0, 1.0, 1.0), (0.3, 1.7, 0.2, 0.9),
                                            (2.0, 0.1, 1.5, 0.05)])
def test_double_pendulum_closed_form(m1, m2, l1, l2):
    g = 9.81
    # det(K0 - w^2 M0) = 0: m1 l1 l2 w^4 - (m1 + m2) g (l1 + l2) w^2 + (m1 + m2) g^2 = 0.
    a, b = (m1 + m2) * (l1 + l2), np.sqrt((m1 + m2) ** 2 * (l1 + l2) ** 2
                                          - 4.0 * m1 * (m1 + m2) * l1 * l2)
    expected = np.sqrt(g * np.array([a - b, a + b]) / (2.0 * m1 * l1 * l2))
    omega = linear_modes(Pendulum((m1, m2), (l1, l2), g)).omega
    np.testing.assert_allclose(omega, expected, rtol=1e-12)
    if (m1, m2, l1, l2) == (1.0, 1.0, 1.0, 1.0):
        np.testing.assert_allclose(omega ** 2, [(2 - np.sqrt(2)) * g, (2 + np.sqrt(2)) * g])


def test_modes_diagonalise_the_linear_model():
    p = Pendulum(RIG.masses, RIG.lengths, joint_damping=(0.002,))
    m0, k0, c0, b0 = linearize(p)
    modes = linear_modes(p)
    v = modes.shapes
    np.testing.assert_allclose(v.T @ m0 @ v, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(v.T @ k0 @ v, np.diag(modes.omega ** 2), atol=1e-9)
    np.testing.assert_allclose(modes.participation, v.T @ b0, rtol=1e-14)
    np.testing.assert_allclose(modes.zeta, np.diag(v.T @ c0 @ v) / (2 * modes.omega))
    assert np.all(np.diff(modes.omega) > 0) and np.all(modes.zeta > 0)
    assert np.all(np.abs(v).max(axis=0) == v.max(axis=0))  # sign convention
    assert modes.as_modes() == Modes(modes.omega, modes.zeta)


def test_static_deflection_under_constant_acceleration():
    # A trolley accelerating at a > 0 makes the whole chain trail straight behind it at
    # theta = -atan(a / g): exact equilibrium of the nonlinear model, and the linear
    # model's static response sum_i v_i p_i / w_i^2 = -1/g per unit input.
    a = 2.0
    theta = np.full(RIG.n, -np.arctan(a / RIG.gravity))
    np.testing.assert_allclose(accelerations(RIG, theta, np.zeros(5), a), 0.0, atol=1e-12)
    modes = linear_modes(RIG)
    static = modes.shapes @ (modes.participation / modes.omega ** 2)
    np.testing.assert_allclose(static, -1.0 / RIG.gravity, rtol=1e-12)
    # Released from rest, only the top cable starts to turn, backwards: -a / l_1.
    np.testing.assert_allclose(accelerations(RIG, np.zeros(5), np.zeros(5), a),
                               [-a / RIG.lengths[0], 0, 0, 0, 0], rtol=1e-12, atol=1e-12)


def test_linearize_is_the_jacobian_of_the_nonlinear_model():
    p = Pendulum((0.3, 0.5, 0.2), (0.4, 0.2, 0.3), joint_damping=(0.01, 0.02, 0.03))
    m0, k0, c0, b0 = linearize(p)
    zero, h = np.zeros(3), 1e-6

    def jac(f):
        return np.column_stack([(f(h * e) - f(-h * e)) / (2 * h) for e in np.eye(3)])

    np.testing.assert_allclose(jac(lambda d: accelerations(p, d, zero, 0.0)),
                               -np.linalg.solve(m0, k0), rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(jac(lambda d: accelerations(p, zero, d, 0.0)),
                               -np.linalg.solve(m0, c0), rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(accelerations(p, zero, zero, 1.0), np.linalg.solve(m0, b0),
                               rtol=1e-12, atol=1e-14)


# --- equations of motion, checked against Euler-Lagrange numerically -------------------

@st.composite
def pendulum_states(draw):
    p, theta, omega = draw(pendulum_configurations())
    return p, theta, omega, draw(st.floats(-2.0, 2.0)), draw(st.floats(-5.0, 5.0))


@settings(max_examples=100, deadline=None)
@given(pendulum_states())
def test_accelerations_satisfy_euler_lagrange(case):
    # The angle rows of the residual vanish (to 1e-8 of the largest term) for any trolley
    # velocity u': the angles see u'' only, so a drive may reset u and u' freely.
    p, theta, omega, u_dot, u_ddot = case
    theta_ddot = accelerations(p, theta, omega, u_ddot)
    torques, scale = residual(p, 0.0, theta, np.concatenate(([u_dot], omega)),
                              np.concatenate(([u_ddot], theta_ddot)))
    assert np.abs(torques[1:]).max() <= 1e-8 * scale


@settings(max_examples=40, deadline=None)
@given(pendulum_states())
def test_mass_matrix_is_the_kinetic_energy_hessian(case):
    p, theta, omega, u_dot, _ = case
    m = mass_matrix(p, theta)
    np.testing.assert_allclose(m, m.T, rtol=0, atol=0)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    kinetic = energy(p, theta, omega, u_dot) - energy(p, theta, np.zeros(p.n), u_dot)
    # T(omega) - T(0) = 1/2 omega M omega + u' (mu l cos theta) . omega: check both terms.
    mu_l = np.cumsum(np.array(p.masses)[::-1])[::-1] * np.array(p.lengths)
    expected = 0.5 * omega @ m @ omega + u_dot * (mu_l * np.cos(theta)) @ omega
    np.testing.assert_allclose(kinetic, expected, rtol=1e-10, atol=1e-12)


def test_energy_of_a_moving_trolley_and_a_raised_pendulum():
    assert energy(RIG, np.zeros(5), np.zeros(5), 2.0) == pytest.approx(0.5 * 0.75 * 4.0)
    single = Pendulum((2.0,), (0.5,))
    assert energy(single, [np.pi / 2], [0.0]) == pytest.approx(2.0 * 9.81 * 0.5)
    # Vectorised over leading axes, as for a simulated trajectory.
    assert energy(RIG, np.zeros((7, 5)), np.zeros((7, 5)), np.zeros(7)).shape == (7,)


# --- integrator -------------------------------------------------------------------------

@pytest.fixture(scope='module')
def sine_run():
    t = np.arange(3001) * DT
    state0 = make_state(RIG)
    return t, simulate(RIG, t, sine_input(t)), reference(RIG, t, sine_input, state0, (0, 3))


def test_accuracy_against_dop853_under_a_smooth_input(sine_run):
    # Measured: max angle error 1.6e-6 rad for angles up to 0.52 rad, and trolley error
    # 1.4e-6 m. Both come from the linear interpolation of the input between 1 kHz
    # samples (the substeps make no difference), not from RK4 (next test).
    _, states, ref = sine_run
    assert np.abs(ref[:, 2:7]).max() > 0.5  # a large, nonlinear swing
    assert np.abs(states[:, 2:7] - ref[:, 2:7]).max() < 5e-6
    assert np.abs(states[:, 0] - ref[:, 0]).max() < 5e-6


def test_rk4_truncation_error_with_an_exactly_represented_input():
    # A trapezoidal acceleration pulse with corners on the samples is exactly what the
    # integrator sees, so this isolates the RK4 error. The reference is restarted at each
    # corner, where the input is not smooth. Measured max angle error: 5.3e-10 rad.
    t = np.arange(3001) * DT
    corners = np.array([0, 100, 600, 800, 1300, 1400, 3000])  # sample indices
    values = np.array([0.0, 0.9, 0.9, -0.9, -0.9, 0.0, 0.0])
    states = simulate(RIG, t, np.interp(t, t[corners], values))
    ref = [make_state(RIG)[None]]
    for k in range(corners.size - 1):
        lo, hi = t[corners[k]], t[corners[k + 1]]
        slope = (values[k + 1] - values[k]) / (hi - lo)
        ref.append(reference(RIG, t[corners[k] + 1:corners[k + 1] + 1],
                             lambda s, k=k, lo=lo, slope=slope: values[k] + slope * (s - lo),
                             ref[-1][-1], (lo, hi)))
    ref = np.concatenate(ref)
    assert np.abs(states[:, 2:7] - ref[:, 2:7]).max() < 3e-9
    assert np.abs(states[:, :2] - ref[:, :2]).max() < 1e-12


def test_trolley_is_integrated_exactly():
    # u'' = a0 + (a1 - a0) t / dt over one step: u and u' are polynomials of degree 3 and 2,
    # which the closed form of step_rk4 reproduces, and so would RK4 (checked here).
    a0, a1, dt, u0, v0 = 0.3, -1.1, 0.01, 0.2, -0.4
    out = step_rk4(RIG, make_state(RIG, u=u0, u_dot=v0), a0, a1, dt)
    exact_u = u0 + v0 * dt + a0 * dt ** 2 / 2 + (a1 - a0) * dt ** 2 / 6
    exact_v = v0 + (a0 + a1) * dt / 2
    assert out[0] == pytest.approx(exact_u, rel=1e-15)
    assert out[1] == pytest.approx(exact_v, rel=1e-15)

    def trolley(t, y):
        return np.array([y[1], a0 + (a1 - a0) * t / dt])

    y, k1 = np.array([u0, v0]), trolley(0.0, [u0, v0])
    k2 = trolley(dt / 2, y + dt / 2 * k1)
    k3 = trolley(dt / 2, y + dt / 2 * k2)
    k4 = trolley(dt, y + dt * k3)
    np.testing.assert_allclose(y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), out[:2], rtol=1e-15)


def test_simulate_is_a_sequence_of_steps_and_substeps_converge():
    t = np.arange(201) * DT
    a = sine_input(t)
    states = simulate(RIG, t, a)
    state = make_state(RIG)
    for k in range(t.size - 1):
        state = step_rk4(RIG, state, a[k], a[k + 1], t[k + 1] - t[k], DEFAULT_SUBSTEPS)
    np.testing.assert_array_equal(state, states[-1])
    fine = simulate(RIG, t, a, substeps=4)
    np.testing.assert_allclose(fine[:, 2:7], states[:, 2:7], rtol=0, atol=1e-10)
    np.testing.assert_allclose(fine[:, 7:], states[:, 7:], rtol=0, atol=1e-9)


@pytest.mark.parametrize('args, field', [
    ((np.zeros(11), 0.0, 0.0, DT), 'state'),
    ((np.zeros(12), 0.0, 0.0, 0.0), 'dt'),
    ((np.zeros(12), 0.0, 0.0, DT, 0), 'substeps'),
])
def test_step_rejects_bad_arguments(args, field):
    with pytest.raises(ValueError, match=field):
        step_rk4(RIG, *args)


def test_simulate_rejects_bad_arguments():
    with pytest.raises(ValueError, match='t'):
        simulate(RIG, [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match='u_ddot'):
        simulate(RIG, [0.0, 1.0], [0.0])
    with pytest.raises(ValueError, match='state'):
        simulate(RIG, [0.0, 1.0], [0.0, 0.0], np.zeros(3))


def test_energy_is_conserved_without_damping_and_input():
    # Released from alternating +-10 deg, which excites the fast modes (|theta'| up to
    # 10 rad/s). Measured relative drift over 10 s at 1 kHz: 1.2e-7.
    t = np.arange(10001) * DT
    theta0 = np.deg2rad([10.0, -10.0, 10.0, -10.0, 10.0])
    states = simulate(RIG, t, np.zeros_like(t), make_state(RIG, theta=theta0))
    _, _, theta, omega = split_state(RIG, states)
    e = energy(RIG, theta, omega)
    assert np.abs(omega).max() > 5.0
    assert np.abs(e - e[0]).max() < 1e-6 * e[0]


def test_energy_decreases_monotonically_with_damping():
    # Measured: every 1 ms step loses at least 2e-10 J (6e-9 of the initial energy).
    p = Pendulum(RIG.masses, RIG.lengths, joint_damping=(0.002,))
    t = np.arange(5001) * DT
    theta0 = np.deg2rad([10.0, -10.0, 10.0, -10.0, 10.0])
    _, _, theta, omega = split_state(p, simulate(p, t, np.zeros_like(t),
                                                 make_state(p, theta=theta0)))
    e = energy(p, theta, omega)
    assert np.all(np.diff(e) < 0.0)
    assert e[-1] < 0.1 * e[0]


def test_small_angle_agreement_with_the_linear_model():
    # Against the linear model under the same sine input, the relative discrepancy is
    # second order in the amplitude: measured 8.2e-4 at 3 deg, 8.8e-6 at 0.3 deg (ratio 93;
    # the smaller includes ~3e-6 from the input interpolation).
    m0, k0, _, b0 = linearize(RIG)
    t = np.arange(3001) * DT
    errors = []
    for amplitude in (0.1, 0.01):

        def rhs(time, y, amplitude=amplitude):
            a = amplitude * sine_input(time)
            return np.concatenate((y[5:], np.linalg.solve(m0, b0 * a - k0 @ y[:5])))

        linear = solve_ivp(rhs, (0, 3), np.zeros(10), method='DOP853', rtol=1e-12,
                           atol=1e-14, t_eval=t).y[:5].T
        nonlinear = simulate(RIG, t, amplitude * sine_input(t))[:, 2:7]
        errors.append(np.abs(nonlinear - linear).max() / np.abs(linear).max())
    assert errors[0] < 2e-3
    assert 50 < errors[0] / errors[1] < 150
