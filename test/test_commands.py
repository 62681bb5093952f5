"""PIC and WIC shapes: the paper's conditions, its own formulation, and scale."""

import numpy as np
import pytest
from families import FAMILY, PIC, WIC
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.commands import pic, shape, wic
from shaped_cmd_ros.design import unit_shape
from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.residual import continuous_residual

RIG = Modes([4.71, 10.3, 17.4, 20.9, 30.6], 0.0)


def _paper_pic(modes, tau, velocity):
    """Solve Eq. 9 in the paper's monomial form (Eq. 3-8): fine for one or two modes."""
    n = len(modes)
    m = 2 * n + 4
    k = np.arange(m + 1)
    rows = []
    for w, z in zip(modes.omega, modes.zeta, strict=True):
        t_mat = np.zeros((m + 1, m + 1))
        for i in range(m + 1):
            t_mat[i, i] = w * w
            if i + 1 <= m:
                t_mat[i, i + 1] = 2 * (i + 1) * z * w
            if i + 2 <= m:
                t_mat[i, i + 2] = (i + 1) * (i + 2)
        s1, s2 = w * (-z + np.sqrt(complex(z * z - 1))), w * (-z - np.sqrt(complex(z * z - 1)))
        e1, e2 = np.exp(s1 * tau), np.exp(s2 * tau)
        big_l = tau ** k.astype(complex)
        big_l[0] = 1 + (s1 * e2 - s2 * e1) / (s2 - s1)
        big_l[1] = tau - (e2 - e1) / (s2 - s1)
        dot_l = np.concatenate([[0.0], k[1:] * tau ** (k[1:] - 1.0)]).astype(complex)
        dot_l[0] = s1 * s2 * (e2 - e1) / (s2 - s1)
        dot_l[1] = 1 - (s2 * e2 - s1 * e1) / (s2 - s1)
        t_inv = np.linalg.inv(t_mat)
        rows += [(big_l @ t_inv).real, (dot_l @ t_inv).real]
    rows.append(np.eye(m + 1)[0])                       # f(0) = 0
    rows.append(tau ** k)                               # f(tau) = 0
    rows.append(np.eye(m + 1)[1])                       # f'(0) = 0
    rows.append(np.concatenate([[0.0], k[1:] * tau ** (k[1:] - 1.0)]))
    rows.append(tau ** (k + 1.0) / (k + 1))             # integral = U
    rhs = np.zeros(m + 1)
    rhs[-1] = velocity
    a = np.linalg.solve(np.array(rows), rhs)
    return lambda t: np.polynomial.polynomial.polyval(t, a)


@pytest.mark.parametrize('modes', [Modes([4.0], 0.0), Modes([3.0, 7.5], [0.05, 0.1])])
def test_pic_equals_the_papers_monomial_solution(modes):
    """Same polynomial as Eq. 9 (where the monomial system is still conditioned): 1e-8."""
    tau, velocity = 1.7, 0.3
    g = unit_shape(PIC, modes, tau)
    t = np.linspace(0.0, tau, 301)
    ours = velocity / tau * g(t / tau)
    theirs = _paper_pic(modes, tau, velocity)(t)
    np.testing.assert_allclose(ours, theirs, atol=1e-8 * np.max(np.abs(ours)))


def test_sizes_follow_the_paper():
    """PIC of order 2N + 4 (Eq. 9); WIC with N + 1 harmonics (Eq. 16)."""
    assert unit_shape(PIC, RIG, 1.2).basis.size == 2 * 5 + 5
    assert unit_shape(WIC, RIG, 1.2).basis.harmonics == 5 + 1


@pytest.mark.parametrize('method', ['pic', 'wic'])
@pytest.mark.parametrize('modes', [RIG, Modes([6.85, 18.45, 26.58], 0.01)])
def test_end_conditions_integral_and_residual(method, modes):
    """f, f' zero at both ends to 1e-12 of the peak, unit integral, zero residual to 1e-12."""
    tau = 1.25
    g = unit_shape(FAMILY[method], modes, tau)
    peak = g.peak()
    for s in (0.0, 1.0):
        assert abs(g(np.array([s]))[0]) <= 1e-12 * peak
        assert abs(g(np.array([s]), 1)[0]) <= 1e-12 * g.peak(1)
    x, w = np.polynomial.legendre.leggauss(200)
    assert np.sum(0.5 * w * g(0.5 * (x + 1))) == pytest.approx(1.0, abs=1e-13)
    assert g(np.array([1.0]), -1)[0] == pytest.approx(1.0, abs=1e-13)
    r = continuous_residual(lambda t: g(t / tau) / tau, tau, modes, velocity=1.0)
    assert np.all(r <= 1e-12)


@pytest.mark.parametrize('basis', [pic.LegendreBasis(15), wic.FourierBasis(6)])
def test_integrals_are_exact(basis):
    """vander(-1) and vander(-2) are the integrals from 0 (checked by Gauss quadrature)."""
    c = np.random.default_rng(3).normal(size=basis.size)
    g = shape.Shape(basis, c)
    x, w = np.polynomial.legendre.leggauss(60)
    for s in (0.3, 1.0):
        nodes, weights = 0.5 * s * (x + 1), 0.5 * s * w
        assert g(np.array([s]), -1)[0] == pytest.approx(np.sum(weights * g(nodes)), abs=1e-13)
        assert g(np.array([s]), -2)[0] == pytest.approx(
            np.sum(weights * g(nodes, -1)), abs=1e-13)
        h = 1e-6
        fd = (g(np.array([s - h]))[0] - g(np.array([s - 3 * h]))[0]) / (2 * h)
        assert g(np.array([s - 2 * h]), 1)[0] == pytest.approx(fd, rel=1e-6, abs=1e-6)


def test_quadrature_rule_has_converged():
    """Doubling the nodes changes no row entry by more than 1e-13: rounding of the sums."""
    modes = Modes(np.geomspace(1.0, 100.0, 20), 0.02)
    basis = pic.LegendreBasis(45)
    rows = shape.residual_rows(basis, modes, 12.0)
    mu = modes.poles * 12.0
    s, w = np.polynomial.legendre.leggauss(2 * shape._quadrature(basis, mu, 0)[0].size)
    s, w = 0.5 * (s + 1), 0.5 * w
    fine = (np.exp(np.outer(mu, 1 - s)) * w) @ basis.vander(s)
    assert np.max(np.abs(rows - fine)) <= 1e-13


def _spread_modes(draw_low, ratios, zeta):
    return Modes(draw_low * np.asarray(ratios), zeta)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(low=st.floats(0.5, 5.0), ratios=st.lists(st.floats(1.0, 100.0), min_size=19, max_size=19),
       zeta=st.floats(0.0, 0.1), periods=st.floats(2.0, 5.0),
       method=st.sampled_from(['pic', 'wic']))
def test_twenty_modes_over_two_decades_stay_exact(low, ratios, zeta, periods, method):
    """Up to 20 modes over two decades: residual <= 1e-9 of U / omega (independent check).

    tau is 2 to 5 periods of the lowest mode: commands of practical size.
    """
    omega = np.sort(np.concatenate([[low], low * np.asarray(ratios)]))
    assume(np.all(np.diff(omega) > 1e-3 * omega[1:]))
    modes = Modes(omega, zeta)
    tau = periods * 2 * np.pi / low
    g = unit_shape(FAMILY[method], modes, tau)
    r = continuous_residual(lambda t: g(t / tau) / tau, tau, modes, velocity=1.0)
    assert np.max(r) <= 1e-9


def test_ill_posed_length_is_reported():
    """Twenty modes in under one period of the lowest: no shape to rounding, a clear error."""
    modes = Modes(np.geomspace(1.0, 80.0, 20), 0.02)
    with pytest.raises(shape.SingularDesign, match='no shape meets'):
        unit_shape(PIC, modes, 4.0)


def test_peak_finds_an_interior_maximum_above_the_grid():
    """Find a maximum between grid points that only its refinement sees.

    The grid's highest point is the end s = 1 (value 1); the true maximum 1 + delta lies
    midway between two grid points near s = 0.494 (the case that refining around the
    grid's argmax alone missed). Peak and extrema to 1e-12 of the closed form.
    """
    from shaped_cmd_ros.commands.maxima import check_grid

    basis = pic.LegendreBasis(5)
    grid = check_grid(basis, 0)[0]
    k = int(np.searchsorted(grid, 0.494))
    s0, half = 0.5 * (grid[k - 1] + grid[k]), 0.5 * (grid[k] - grid[k - 1])
    kappa = 1.5
    delta = 0.5 * kappa * half ** 2       # the grid points beside s0 lie near 1 - delta
    u1 = 1.0 - s0
    beta = (kappa * u1 ** 2 - delta) / u1 ** 4   # q(1) = 1

    def q(s):
        u = np.asarray(s) - s0
        return 1.0 + delta - kappa * u ** 2 + beta * u ** 4

    x = np.linspace(-1.0, 1.0, 50)
    g = shape.Shape(basis, np.polynomial.legendre.legfit(x, q(0.5 * (x + 1.0)), 4))
    on_grid = np.abs(g(grid))
    assert int(np.argmax(on_grid)) == grid.size - 1 and on_grid.max() < 1.0 + delta
    assert g.peak() == pytest.approx(1.0 + delta, abs=1e-12)
    low, high = g.extrema()
    assert high == pytest.approx(1.0 + delta, abs=1e-12)
    assert low == pytest.approx(1.0 + delta - kappa ** 2 / (4.0 * beta), abs=1e-12)
