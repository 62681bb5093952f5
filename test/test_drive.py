"""Tests of the trolley drives: coupled model, closed-loop linearisation, no drift, accuracy."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lagrange import pendulum_configurations, residual
from scipy.integrate import solve_ivp

from shaped_cmd_ros.config import PlantConfig, ShaperConfig, parse_ros_args
from shaped_cmd_ros.plant import kernels
from shaped_cmd_ros.plant.drive import (
    IdealDrive,
    Plant,
    Reference,
    Servo,
    coupled_accelerations,
    format_modes,
    plant_from_config,
)
from shaped_cmd_ros.plant.pendulum import (
    Pendulum,
    advance,
    energy,
    linear_modes,
    make_state,
    split_state,
)
from shaped_cmd_ros.plant.report import main

RIG = Pendulum(masses=(0.21, 0.11, 0.21, 0.11, 0.11), lengths=(0.15, 0.15, 0.10, 0.10, 0.10))
# Damping strong enough that a swing dies out in a few seconds.
DAMPED_RIG = Pendulum(RIG.masses, RIG.lengths, joint_damping=(0.1,))
RIG_SERVO = Servo(trolley_mass=0.5, bandwidth=30.0)
CRANE = Pendulum(masses=(4000.0,), lengths=(12.0,))  # config/servo_pendulum.yaml
CRANE_SERVO = Servo(trolley_mass=1500.0, bandwidth=3.0, max_force=10000.0)
DT = 1e-3


def cycloid(distance, duration):
    """Return t -> (p, v, a): a rest-to-rest move of distance [m] in duration [s], from 0."""

    def at(t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, duration)
        phase = 2.0 * np.pi * t / duration
        return (distance * (t / duration - np.sin(phase) / (2.0 * np.pi)),
                distance / duration * (1.0 - np.cos(phase)),
                2.0 * np.pi * distance / duration ** 2 * np.sin(phase))

    return at


# --- coupled model, against Euler-Lagrange ----------------------------------------------

@st.composite
def coupled_states(draw):
    p, theta, omega = draw(pendulum_configurations())
    floats = st.floats
    return (p, draw(floats(0.01, 5.0)), theta, omega, draw(floats(-2.0, 2.0)),
            draw(floats(-20.0, 20.0)))


@settings(max_examples=100, deadline=None)
@given(coupled_states())
def test_coupled_accelerations_satisfy_euler_lagrange(case):
    # Every row, the trolley's included: the force that the motion needs is the force
    # applied, and the joint torques beyond the damping's vanish (to 1e-8 of the largest
    # term), for random masses, lengths and large angles.
    p, trolley_mass, theta, omega, x_dot, force = case
    x_ddot, theta_ddot = coupled_accelerations(p, trolley_mass, theta, omega, force)
    needed, scale = residual(p, trolley_mass, theta, np.concatenate(([x_dot], omega)),
                             np.concatenate(([x_ddot], theta_ddot)))
    scale = max(scale, abs(force))
    assert abs(needed[0] - force) <= 1e-8 * scale
    assert np.abs(needed[1:]).max() <= 1e-8 * scale


def test_a_push_from_rest_moves_the_trolley_alone_first():
    # At rest the cable is vertical and pulls nothing sideways: x'' = F / m_t, and the
    # cable turns back at -x'' / l.
    p = Pendulum((3.0,), (2.0,))
    x_ddot, theta_ddot = coupled_accelerations(p, 1.5, [0.0], [0.0], 6.0)
    assert x_ddot == pytest.approx(4.0, rel=1e-14)
    np.testing.assert_allclose(theta_ddot, [-2.0], rtol=1e-14)


def test_free_trolley_conserves_momentum_and_energy():
    # No force, no damping: the horizontal momentum m_tot x' + sum mu_i l_i cos(theta_i)
    # theta_i' and the total energy stay constant. Measured over 5 s at 1 kHz from
    # alternating 20 deg (|theta'| up to 7 rad/s): momentum to 3.6e-8 relative, energy to
    # 2.1e-7 (the RK4 error; both invariants are nonlinear in the state).
    trolley = 0.4
    drive = np.array([trolley, trolley + sum(RIG.masses), 0.0, 0.0, 0.0, 0.0])
    state = make_state(RIG, u_dot=0.3, theta=np.deg2rad([20, -20, 20, -20, 20]))
    mu_l = np.cumsum(np.array(RIG.masses)[::-1])[::-1] * np.array(RIG.lengths)

    def invariants(s):
        _, x_dot, theta, omega = split_state(RIG, s)
        momentum = (trolley + sum(RIG.masses)) * x_dot + mu_l @ (np.cos(theta) * omega)
        return momentum, energy(RIG, theta, omega, x_dot) + 0.5 * trolley * x_dot ** 2

    p0, e0 = invariants(state)
    worst_p = worst_e = 0.0
    for _ in range(5000):
        state = advance(RIG, drive, state, (0.0, 0.0, 0.0), 0.0, DT, 1)
        p, e = invariants(state)
        worst_p, worst_e = max(worst_p, abs(p - p0)), max(worst_e, abs(e - e0))
    assert np.abs(state[2 + RIG.n:]).max() > 1.0  # a lively motion
    assert worst_p < 1e-7 * abs(p0)
    assert worst_e < 1e-6 * e0


# --- servo parameters -------------------------------------------------------------------

def test_gain_rule():
    g = CRANE_SERVO.gains(CRANE)
    assert g == pytest.approx((5500.0 * 9.0, 2 * 0.7 * 3.0 * 5500.0, 5500.0, 10000.0))
    g = Servo(1500.0, 3.0, feedforward=False).gains(CRANE)
    assert g.kff == 0.0 and g.max_force == np.inf


@pytest.mark.parametrize('kwargs, field', [
    ({'trolley_mass': 0.0, 'bandwidth': 1.0}, 'trolley_mass'),
    ({'trolley_mass': 1.0, 'bandwidth': -1.0}, 'bandwidth'),
    ({'trolley_mass': 1.0, 'bandwidth': np.nan}, 'bandwidth'),
    ({'trolley_mass': 1.0, 'bandwidth': 1.0, 'damping': 0.0}, 'damping'),
    ({'trolley_mass': 1.0, 'bandwidth': 1.0, 'max_force': -1.0}, 'max_force'),
    ({'trolley_mass': 1.0, 'bandwidth': 1.0, 'feedforward': 1}, 'feedforward'),
])
def test_invalid_servo_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Servo(**kwargs)


def test_reference_extrapolates_at_constant_acceleration():
    r = Reference(1.0, 2.0, -0.5)
    assert r.advanced(2.0) == pytest.approx((1.0 + 4.0 - 1.0, 1.0, -0.5))
    assert r.advanced(2.0).advanced(-2.0) == pytest.approx(r)


# --- linearisation and modes -----------------------------------------------------------

@pytest.mark.parametrize('plant', [
    Plant(Pendulum((0.3, 0.5, 0.2), (0.4, 0.2, 0.3), joint_damping=(0.01, 0.02, 0.03)),
          Servo(0.7, 12.0, 0.6)),
    Plant(Pendulum((0.3, 0.5, 0.2), (0.4, 0.2, 0.3), joint_damping=(0.01, 0.02, 0.03))),
    Plant(CRANE, CRANE_SERVO),
], ids=['servo', 'ideal', 'crane'])
def test_linearize_is_the_jacobian_of_the_closed_loop(plant):
    a, b = plant.linearize()
    size = 2 + 2 * plant.pendulum.n
    zero, h = np.zeros(size), 1e-6

    def jac(f, dim):
        return np.column_stack([(f(h * e) - f(-h * e)) / (2 * h) for e in np.eye(dim)])

    rest = Reference(0.0, 0.0, 0.0)
    scale = np.abs(a).max()
    np.testing.assert_allclose(jac(lambda d: plant.derivative(d, rest), size), a,
                               rtol=1e-7, atol=1e-7 * scale)
    np.testing.assert_allclose(jac(lambda d: plant.derivative(zero, Reference(*d)), 3), b,
                               rtol=1e-7, atol=1e-7 * np.abs(b).max())


def test_ideal_modes_are_the_pendulum_modes_with_their_share_of_the_swing():
    modes = Plant(RIG).modes()
    linear = linear_modes(RIG)
    np.testing.assert_allclose(modes.omega, linear.omega, rtol=1e-12)
    np.testing.assert_allclose(modes.zeta, 0.0, atol=1e-12)
    # Velocity step U = 1: q_k = p_k sin(w_k t) / w_k, swing sum_i l_i v_ik q_k.
    amplitude = np.abs(np.array(RIG.lengths) @ linear.shapes * linear.participation
                       / linear.omega)
    np.testing.assert_allclose(modes.share, amplitude / amplitude.sum(), rtol=1e-9)
    assert np.all(modes.oscillatory)


def test_servo_modes_limits():
    # A stiff loop leaves the swing at sqrt(g / l); a payload of negligible mass leaves the
    # loop with the poles of s^2 + 2 zeta w_b s + w_b^2; feedforward moves no pole.
    stiff = Plant(CRANE, Servo(1500.0, 300.0)).modes()
    swing = stiff.omega[stiff.oscillatory][0]
    assert swing == pytest.approx(np.sqrt(9.81 / 12.0), rel=1e-4)
    light = Plant(Pendulum((1e-6,), (1.0,)), Servo(1.0, 5.0, 0.5)).modes()
    drive = np.argmin(np.abs(light.omega - 5.0))
    assert light.omega[drive] == pytest.approx(5.0, rel=1e-5)
    assert light.zeta[drive] == pytest.approx(0.5, rel=1e-5)
    with_ff, without = (Plant(CRANE, Servo(1500.0, 0.5, 0.7, ff)).modes() for ff in (True, False))
    np.testing.assert_allclose(with_ff.omega, without.omega, rtol=1e-12)
    assert not np.allclose(with_ff.share, without.share)  # two vibration modes here


def test_crane_swing_mode_with_the_servo():
    # config/servo_pendulum.yaml: 12 m, 4000 kg under a 1500 kg trolley, w_b = 3 rad/s.
    # Measured: 0.8790 rad/s (2.8 % below sqrt(g / l) = 0.9042), damping ratio 0.0115,
    # and two real poles at 2.77 and 12.6 rad/s.
    modes = Plant(CRANE, CRANE_SERVO).modes()
    swing = np.flatnonzero(modes.oscillatory)
    assert swing.size == 1 and modes.share[swing[0]] == 1.0
    assert modes.omega[swing[0]] == pytest.approx(0.8790, abs=1e-4)
    assert modes.zeta[swing[0]] == pytest.approx(0.0115, abs=1e-4)
    np.testing.assert_allclose(modes.omega[~modes.oscillatory], [2.7685, 12.611], rtol=1e-4)
    assert np.all(modes.zeta > 0.0)  # stable
    table = format_modes(Plant(CRANE, CRANE_SERVO))
    assert 'servo drive' in table and 'ideal drive' in table and '0.87903' in table


# --- no drift ---------------------------------------------------------------------------

def stream(plant, move, duration, dropped, rate=500.0):
    """Run the plant as the node does: steps of DT, each from the latest setpoint.

    Setpoints come at ``rate`` [Hz] from ``move``; those whose index is in ``dropped``
    never arrive, and the plant extrapolates the one before, at its own time.
    """
    steps = round(duration / DT)
    period = round(1.0 / (rate * DT))  # steps between setpoints
    state = make_state(plant.pendulum)
    latest, latest_step = Reference(0.0, 0.0, 0.0), 0
    states = [state]
    for k in range(steps):
        if k % period == 0 and k // period not in dropped:
            latest, latest_step = Reference(*map(float, move(k * DT))), k
        state = plant.step(state, latest.advanced((k - latest_step) * DT), DT)
        states.append(state)
    return np.array(states)


def gaps(seed, count=6):
    """Return indices of setpoints (500 Hz) lost in gaps of 50 to 200 ms during a move."""
    rng = np.random.default_rng(seed)
    starts = rng.integers(50, 1400, size=count)
    return {int(i) for s, n in zip(starts, rng.integers(25, 101, size=count), strict=True)
            for i in range(s, s + n)}


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_ideal_drive_ends_on_the_goal_after_gaps_in_the_setpoints(seed):
    move = cycloid(1.0, 3.0)
    states = stream(Plant(RIG), move, 4.0, gaps(seed))
    u, u_dot, theta, _ = split_state(RIG, states)
    assert np.abs(theta).max() > 0.01  # the gaps did shake the pendulum
    # From the first setpoint after the move the trolley is exactly on it.
    np.testing.assert_allclose(u[3100:], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(u_dot[3100:], 0.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize('seed', [1, 2])
def test_servo_ends_on_the_goal_after_gaps_in_the_setpoints(seed):
    # Joint damping lets the swing that the gaps leave die out within the run (the
    # servo holds the trolley only as still as the swing's reaction lets it). Measured
    # after 20 s: 9e-7 m off the goal, 5e-6 m/s, swing 3e-4 rad (from 0.12 rad).
    move = cycloid(1.0, 3.0)
    states = stream(Plant(DAMPED_RIG, RIG_SERVO), move, 20.0, gaps(seed))
    u, u_dot, theta, _ = split_state(RIG, states)
    assert np.abs(theta).max() > 0.05
    assert abs(u[-1] - 1.0) < 1e-5 and abs(u_dot[-1]) < 5e-5
    assert np.abs(theta[-1]).max() < 2e-3


def test_ideal_simulate_puts_the_trolley_on_the_samples():
    t = np.arange(2001) * DT
    p, v, a = cycloid(0.5, 1.5)(t)
    states = Plant(RIG).simulate(t, p, v, a)
    np.testing.assert_array_equal(states[:, 0], p)
    np.testing.assert_array_equal(states[:, 1], v)


# --- integration accuracy ---------------------------------------------------------------

def piecewise_linear_acceleration(corners, values):
    """Return t -> Reference of a piecewise-linear acceleration from rest at 0, exact."""
    corners, values = np.asarray(corners, float), np.asarray(values, float)
    start = [Reference(0.0, 0.0, values[0])]
    for k in range(corners.size - 1):
        h = corners[k + 1] - corners[k]
        p, v, a = start[-1]
        jerk = (values[k + 1] - values[k]) / h
        start.append(Reference(p + v * h + a * h * h / 2 + jerk * h ** 3 / 6,
                               v + a * h + jerk * h * h / 2, values[k + 1]))

    def at(t):
        k = min(max(np.searchsorted(corners, t, side='right') - 1, 0), corners.size - 2)
        s = t - corners[k]
        p, v, a = start[k]
        jerk = (values[k + 1] - values[k]) / (corners[k + 1] - corners[k])
        return Reference(p + v * s + a * s * s / 2 + jerk * s ** 3 / 6,
                         v + a * s + jerk * s * s / 2, a + jerk * s)

    return at


@pytest.mark.parametrize('plant, amplitude, bound', [
    (Plant(RIG, RIG_SERVO), 0.9, 2e-9),
    (Plant(CRANE, CRANE_SERVO), 0.3, 1e-11),
], ids=['rig', 'crane'])
def test_coupled_rk4_against_dop853(plant, amplitude, bound):
    # A trapezoidal acceleration pulse with corners on the samples is exactly what the
    # integrator sees, so this isolates the RK4 error; DOP853 (rtol 1e-12, atol 1e-14) is
    # restarted at each corner. Measured over 3 s at 1 kHz: on the rig (servo poles up to
    # 73 rad/s, angles up to 0.51 rad) 4.2e-10 rad and 3.2e-11 m on the trolley; on the
    # crane below the reference's own error, 1.6e-13 rad and 1.9e-12 m.
    t = np.arange(3001) * DT
    corners = t[[0, 100, 600, 800, 1300, 1400, 3000]]
    ref = piecewise_linear_acceleration(
        corners, amplitude * np.array([0.0, 1, 1, -1, -1, 0, 0]))
    samples = np.array([ref(s) for s in t])
    states = plant.simulate(t, *samples.T)
    exact = [states[:1]]
    for k in range(corners.size - 1):
        sol = solve_ivp(lambda s, y: plant.derivative(y, ref(s)), (corners[k], corners[k + 1]),
                        exact[-1][-1], method='DOP853', rtol=1e-12, atol=1e-14,
                        t_eval=t[(t > corners[k]) & (t <= corners[k + 1])])
        assert sol.success
        exact.append(sol.y.T)
    exact = np.concatenate(exact)
    n = plant.pendulum.n
    assert np.abs(exact[:, 2:2 + n]).max() > 0.003
    assert np.abs(states[:, 2:2 + n] - exact[:, 2:2 + n]).max() < bound
    assert np.abs(states[:, 0] - exact[:, 0]).max() < bound


# --- compiled path against the interpreted one ------------------------------------------

# Runs here compiled, and in a subprocess with NUMBA_DISABLE_JIT=1 interpreted.
CASE = '''
import numpy as np
from shaped_cmd_ros.plant.drive import Plant, Servo
from shaped_cmd_ros.plant.pendulum import Pendulum, simulate
p = Pendulum((0.21, 0.11, 0.21, 0.11, 0.11), (0.15, 0.15, 0.10, 0.10, 0.10),
             joint_damping=(0.002,))
t = np.arange(301) * 1e-3
a = 0.9 * np.sin(2 * np.pi * t)
servo = Plant(p, Servo(0.5, 30.0, max_force=0.3)).simulate(t, 0.1 * t, 0.1, a)
result = {'fixed': simulate(p, t, a).tolist(), 'servo': servo.tolist()}
'''


@pytest.mark.slow
def test_compiled_kernels_equal_the_interpreted_source():
    # NUMBA_DISABLE_JIT=1 runs the same source in the interpreter (the reference path).
    # Measured difference: at most 2 ulp-level (4e-16) of the state's scale.
    env = dict(os.environ, NUMBA_DISABLE_JIT='1')
    script = CASE + 'import json, sys\njson.dump(result, sys.stdout)\n'
    out = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True,
                         text=True, check=True, timeout=300).stdout
    interpreted = json.loads(out)
    namespace = {}
    exec(CASE, namespace)
    compiled = namespace['result']
    assert kernels.rk4.signatures  # this process did run compiled code
    for key in ('fixed', 'servo'):
        got, expected = np.array(compiled[key]), np.array(interpreted[key])
        assert np.abs(expected[:, 2:]).max() > 1e-3
        np.testing.assert_allclose(got, expected, rtol=0,
                                   atol=1e-14 * np.abs(expected).max())


def test_drive_describes_itself():
    assert 'ideal' in IdealDrive().describe(RIG)
    text = CRANE_SERVO.describe(CRANE)
    assert '1500 kg' in text and 'Kp 4.95e+04 N/m' in text and '10000 N' in text


# --- config/servo_pendulum.yaml and the modes report -----------------------------------

SERVO_FILE = os.path.join(os.path.dirname(__file__), '..', 'config', 'servo_pendulum.yaml')


def test_servo_config_file_is_the_crane():
    args = ['--ros-args', '--params-file', SERVO_FILE]
    plant = plant_from_config(PlantConfig.from_values(parse_ros_args(args, 'plant')[0]))
    assert plant == Plant(CRANE, CRANE_SERVO)
    shaper = ShaperConfig.from_values(parse_ros_args(args, 'shaper')[0])
    assert shaper.natural_frequencies[0] == pytest.approx(np.sqrt(9.81 / 12.0), abs=5e-6)
    assert (shaper.max_acceleration, shaper.max_velocity) == (0.3, 0.5)
    # The rigid feedforward force of a move stays well inside the force limit.
    assert 5500.0 * shaper.max_acceleration < 0.2 * CRANE_SERVO.max_force


def test_report_prints_the_table_or_one_error_line(capsys):
    assert main(['--ros-args', '--params-file', SERVO_FILE]) == 0
    out = capsys.readouterr().out
    assert out == format_modes(Plant(CRANE, CRANE_SERVO)) + '\n'
    assert main(['--ros-args', '--params-file', SERVO_FILE, '-p', 'drive_bandwidth:=0']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'drive_bandwidth' in err[0]
