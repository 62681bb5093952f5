"""The independent residual evaluator against closed forms and an ODE solver."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.residual import continuous_residual, modal_state, residual


def _ode_state(f, dt, omega, zeta, hold):
    """Integrate q'' + 2 zeta omega q' + omega^2 q = f(t) with scipy at tight tolerance."""
    n = f.size
    t_end = n * dt if hold == 'zoh' else (n - 1) * dt

    def u(t):
        k = min(int(t / dt), n - 1)
        if hold == 'zoh':
            return f[k]
        k = min(k, n - 2)
        return f[k] + (f[k + 1] - f[k]) * (t / dt - k)

    def rhs(t, y):
        return [y[1], u(t) - 2 * zeta * omega * y[1] - omega ** 2 * y[0]]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], method='DOP853', rtol=1e-12, atol=1e-14,
                    max_step=dt / 3)
    q, qd = sol.y[:, -1]
    lam = Modes([omega], zeta).poles[0]
    return qd - np.conj(lam) * q


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(st.floats(0.5, 40.0), st.floats(0.0, 0.5), st.sampled_from(['zoh', 'foh']),
       st.integers(0, 2 ** 31))
def test_modal_state_matches_ode_solver(omega, zeta, hold, seed):
    """Exact discretisation: agreement with DOP853 at rtol 1e-12 to 1e-8 of the state."""
    f = np.random.default_rng(seed).normal(size=40)
    dt = 0.02
    z = modal_state(f, dt, Modes([omega], zeta), hold)[0]
    ref = _ode_state(f, dt, omega, zeta, hold)
    assert abs(z - ref) <= 1e-8 * max(1.0, abs(ref))


def test_unshaped_step_is_100_percent():
    """A velocity step of U (one impulse) leaves U / omega: residual 1 for any damping."""
    dt = 1e-6
    for zeta in (0.0, 0.3):
        m = Modes([3.0], zeta)
        r = residual(np.array([0.5 / dt]), dt, m, velocity=0.5)
        assert r[0] == pytest.approx(1.0, rel=1e-5)


def test_rectangular_pulse_closed_form():
    """An undamped mode after a pulse of length T: |2 sin(omega T / 2) / (omega T)|."""
    dt, n = 1e-3, 700
    omega = np.array([1.0, 4.0, 8.975979010256552])  # the last: omega T = 2 pi, cancelled
    r = residual(np.full(n, 2.0), dt, Modes(omega))
    big_t = n * dt
    np.testing.assert_allclose(r, np.abs(np.sinc(omega * big_t / 2 / np.pi)), atol=1e-12)


def test_foh_error_bound_on_a_smooth_signal():
    """Linear interpolation error bound: |dZ| / U <= T h^2 max|f''| / (8 U)."""
    m = Modes([2.0, 7.0], 0.05)
    big_t = 3.0

    def f(t):
        return np.sin(np.pi * t / big_t) ** 2

    exact = continuous_residual(f, big_t, m, velocity=big_t / 2)
    for h in (1e-2, 3e-3):
        t = np.linspace(0.0, big_t, int(round(big_t / h)) + 1)
        r = residual(f(t), t[1] - t[0], m, velocity=big_t / 2, hold='foh')
        bound = big_t * h ** 2 * (2 * (np.pi / big_t) ** 2) / 8 / (big_t / 2)
        assert np.all(np.abs(r - exact) <= bound)


def test_continuous_residual_of_a_half_sine():
    """Closed form for f = sin(pi t / T) on an undamped mode."""
    big_t, omega = 2.0, 5.0
    a = np.pi / big_t
    # Z = int_0^T sin(a t) exp(i omega (T - t)) dt, magnitude by the closed form.
    z = a * (1 + np.exp(1j * omega * big_t)) / (a * a - omega * omega)
    r = continuous_residual(lambda t: np.sin(a * t), big_t, Modes([omega]), velocity=2 / a)
    assert r[0] == pytest.approx(abs(z) / (2 / a), rel=1e-12)


def test_bad_hold_and_zero_velocity():
    with pytest.raises(ValueError, match='hold'):
        modal_state(np.ones(3), 0.1, Modes([1.0]), hold='cubic')
    with pytest.raises(ValueError, match='zero'):
        residual(np.zeros(3), 0.1, Modes([1.0]))
