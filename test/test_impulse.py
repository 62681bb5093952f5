"""Classical input shapers: zero vibration, robustness, EI from its definition, convolution."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from shaped_cmd_ros.commands.impulse import (
    SHAPERS,
    Shaper,
    convolve,
    ei,
    multi_mode,
    residual,
    zv,
    zvd,
)
from shaped_cmd_ros.config import METHODS

omegas = st.floats(0.5, 200.0)
zetas = st.floats(0.0, 0.3)
modes = st.lists(st.tuples(omegas, zetas), min_size=1, max_size=4)

# Zero vibration in double precision: phases omega_d t reach ~2500 rad for the widest
# mode spread, so time rounding alone leaves ~1e-13.
ZERO = 1e-12


def damped_period(omega, zeta):
    return 2 * math.pi / (omega * math.sqrt(1 - zeta**2))


def assert_unit_positive(shaper):
    assert np.all(shaper.amplitudes > 0)
    assert abs(shaper.amplitudes.sum() - 1) < 1e-12


def band_width(shaper, omega, zeta, level, lo=0.2, hi=3.0, n=200_001):
    """Width [rad/s] of the contiguous frequency band around omega where V <= level."""
    grid = omega * np.linspace(lo, hi, n)
    inside = residual(shaper, grid, zeta) <= level
    k = int(np.argmin(np.abs(grid - omega)))
    assert inside[k]
    left = k - np.argmin(inside[k::-1]) + 1
    right = k + np.argmin(inside[k:]) - 1
    return grid[right] - grid[left]


def ei_zeros(shaper, omega, zeta):
    """Return the frequencies [rad/s] where the EI's residual vanishes, below and above omega."""
    found = []
    for bounds in [(0.5 * omega, omega), (omega, 2.0 * omega)]:
        res = minimize_scalar(
            lambda w: residual(shaper, w, zeta),
            bounds=bounds,
            method="bounded",
            options={"xatol": 1e-12 * omega},
        )
        assert res.fun < 1e-8
        found.append(res.x)
    return found


def test_every_impulse_method_is_registered_and_cancels_its_mode():
    """The config's impulse methods are the registry's, each meeting its own definition.

    make_planner sends every method but pic, wic, torb and ruckig to the registry. At its
    design mode ZV and ZVD leave nothing, EI its vtol (5 % by default).
    """
    assert set(SHAPERS) == set(METHODS) - {"pic", "wic", "torb", "ruckig"}
    left = {"zv": 0.0, "zvd": 0.0, "ei": 0.05}
    for name, design in SHAPERS.items():
        s = design(3.0, 0.05)
        assert_unit_positive(s)
        assert abs(residual(s, 3.0, 0.05) - left[name]) <= ZERO, name
        one = multi_mode(name, [3.0], [0.05])
        np.testing.assert_array_equal(one.amplitudes, s.amplitudes)
        np.testing.assert_array_equal(one.times, s.times)


def test_zv_undamped_known_values():
    omega = 3.0
    s = zv(omega, 0.0)
    np.testing.assert_allclose(s.amplitudes, [0.5, 0.5], rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.times, [0.0, math.pi / omega], rtol=1e-15, atol=0)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.3, 0.9])
def test_zv_zvd_closed_forms(zeta):
    omega = 4.2
    k = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    td = damped_period(omega, zeta)
    np.testing.assert_allclose(zv(omega, zeta).amplitudes, np.array([1, k]) / (1 + k), rtol=1e-14)
    np.testing.assert_allclose(
        zvd(omega, zeta).amplitudes, np.array([1, 2 * k, k * k]) / (1 + k) ** 2, rtol=1e-14
    )
    np.testing.assert_allclose(zvd(omega, zeta).times, [0, td / 2, td], rtol=1e-14)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.1, 0.2, 0.3])
def test_durations(zeta):
    omega = 2.5
    td = damped_period(omega, zeta)
    assert zv(omega, zeta).duration == pytest.approx(td / 2, rel=1e-12)
    assert zvd(omega, zeta).duration == pytest.approx(td, rel=1e-12)
    # The exact (zero-slope) EI is Td long undamped and up to 2.5 % shorter for zeta <= 0.3.
    assert 0.975 * td <= ei(omega, zeta).duration <= td * (1 + 1e-12)
    if zeta == 0.0:
        assert ei(omega, zeta).duration == pytest.approx(td, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(omegas, zetas, st.sampled_from([zv, zvd]))
def test_zero_vibration_at_design_mode(omega, zeta, design):
    s = design(omega, zeta)
    assert_unit_positive(s)
    assert residual(s, omega, zeta) <= ZERO


@settings(max_examples=150, deadline=None)
@given(modes, st.sampled_from(["zv", "zvd"]))
def test_multi_mode_zero_vibration_at_every_mode(ms, kind):
    w, z = np.array(ms).T
    s = multi_mode(kind, w, z)
    assert_unit_positive(s)
    assert np.all(np.diff(s.times) > 0)
    assert s.duration == pytest.approx(sum(SHAPERS[kind](*m).duration for m in ms), rel=1e-12)
    assert np.all(residual(s, w, z) <= ZERO)


@settings(max_examples=25, deadline=None)
@given(modes)
def test_multi_mode_ei_bounded_at_every_mode(ms):
    w, z = np.array(ms).T
    s = multi_mode("ei", w, z, vtol=0.05)
    assert_unit_positive(s)
    # V is multiplicative under convolution and each factor is <= 1.
    assert np.all(residual(s, w, z) <= 0.05 * (1 + 1e-9))


def test_multi_mode_broadcasts_zeta():
    a = multi_mode("zvd", [1.0, 5.0], 0.1)
    b = convolve(zvd(1.0, 0.1), zvd(5.0, 0.1))
    np.testing.assert_array_equal(a.amplitudes, b.amplitudes)
    np.testing.assert_array_equal(a.times, b.times)


@pytest.mark.parametrize("omega, zeta", [(1.0, 0.0), (30.0, 0.05), (150.0, 0.3)])
def test_zvd_zero_slope_at_nominal(omega, zeta):
    # V = |.| has a kink at a simple zero, so a central difference would read 0 for ZV too;
    # one-sided differences of h = 1e-4 (relative) give the normalised slope
    # omega dV/domega: O(h) for ZVD's double zero, O(1) for ZV (pi/2 undamped, 0.89 at zeta = 0.3).
    h = 1e-4
    for side in (-1, 1):
        w = omega * (1 + side * h)
        assert residual(zvd(omega, zeta), w, zeta) / h < 1e-3
        assert residual(zv(omega, zeta), w, zeta) / h > 0.5


EI_CASES = [(z, v) for z in [0.0, 0.05, 0.1, 0.2, 0.3] for v in [0.02, 0.05, 0.1, 0.15]]


@pytest.mark.parametrize("zeta, vtol", EI_CASES)
def test_ei_definition(zeta, vtol):
    omega = 7.3
    s = ei(omega, zeta, vtol)
    assert_unit_positive(s)
    assert residual(s, omega, zeta) == pytest.approx(vtol, abs=1e-9)
    # The hump sits on the design mode: central difference, V smooth there.
    h = 1e-5
    slope = (residual(s, omega * (1 + h), zeta) - residual(s, omega * (1 - h), zeta)) / (2 * h)
    assert abs(slope) < 1e-6
    w_lo, w_hi = ei_zeros(s, omega, zeta)
    assert w_lo < omega < w_hi
    band = np.linspace(w_lo, w_hi, 20_001)
    assert residual(s, band, zeta).max() <= vtol * (1 + 1e-9)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.1, 0.2, 0.3])
def test_ei_five_percent_band_wider_than_zvd(zeta):
    omega = 7.3
    width_ei = band_width(ei(omega, zeta, 0.05), omega, zeta, 0.05)
    width_zvd = band_width(zvd(omega, zeta), omega, zeta, 0.05)
    assert width_ei > 1.3 * width_zvd


@pytest.mark.parametrize("vtol", [0.01, 0.05, 0.3, 0.9])
def test_ei_undamped_closed_form(vtol):
    omega = 5.0
    s = ei(omega, 0.0, vtol)
    expected = [(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4]
    np.testing.assert_allclose(s.amplitudes, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.times, [0, math.pi / omega, 2 * math.pi / omega], rtol=1e-12)


def test_ei_is_continuous_in_zeta_at_zero():
    a, b = ei(5.0, 0.0), ei(5.0, 1e-7)
    np.testing.assert_allclose(b.amplitudes, a.amplitudes, atol=1e-6)
    np.testing.assert_allclose(b.times, a.times, rtol=1e-6)


def singhose_ei_fit(zeta, vtol):
    """Singhose's published curve fit of the damped EI (0 <= zeta <= 0.3, vtol <= 0.15).

    Returns amplitudes and times in units of Td; the fit fixes t3 = Td.
    """
    a1 = 0.249684 + 0.249623 * vtol + 0.800081 * zeta + 1.23328 * vtol * zeta
    a1 += (0.495987 + 3.17316 * vtol) * zeta**2
    a3 = 0.251489 + 0.21474 * vtol - 0.832493 * zeta + 1.41498 * vtol * zeta
    a3 += (0.851806 - 4.90094 * vtol) * zeta**2
    t2 = 0.499899 + vtol * (0.461586 * zeta + 4.26169 * zeta**2 + 1.75601 * zeta**3)
    t2 += vtol**2 * (8.57843 * zeta - 108.644 * zeta**2 + 336.989 * zeta**3)
    return np.array([a1, 1 - a1 - a3, a3]), np.array([0.0, t2, 1.0])


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
def test_ei_against_singhose_curve_fit(zeta):
    # The fit's amplitudes agree to 2.5e-3 and its impulse-time ratio t2/t3 to 5e-4; it pins
    # t3 = Td where the exact zero-slope EI is up to 2.4 % shorter (0.9766 Td at zeta = 0.3).
    omega, vtol = 3.0, 0.05
    s = ei(omega, zeta, vtol)
    amplitudes, times = singhose_ei_fit(zeta, vtol)
    np.testing.assert_allclose(s.amplitudes, amplitudes, rtol=0, atol=2.5e-3)
    assert s.times[1] / s.times[2] == pytest.approx(times[1], abs=5e-4)
    assert s.duration / damped_period(omega, zeta) == pytest.approx(1.0, abs=2.5e-2)


def test_ei_reports_where_it_does_not_exist():
    with pytest.raises(ValueError, match="EI"):
        ei(1.0, 0.6, 0.15)


def test_convolution_of_zv_with_itself_is_zvd():
    a, b = convolve(zv(2.0, 0.1), zv(2.0, 0.1)), zvd(2.0, 0.1)
    np.testing.assert_allclose(a.amplitudes, b.amplitudes, rtol=1e-15)
    np.testing.assert_allclose(a.times, b.times, rtol=1e-15)


def test_convolution_identity_products_and_merging():
    identity = Shaper(np.array([1.0]), np.array([0.0]))
    s = ei(3.0, 0.1)
    np.testing.assert_array_equal(convolve(identity, s).amplitudes, s.amplitudes)
    np.testing.assert_array_equal(convolve(s).times, s.times)
    half = np.array([0.5, 0.5])
    near = convolve(Shaper(half, [0.0, 1.0]), Shaper(half, [0.0, 1.0 + 1e-14]))
    np.testing.assert_allclose(near.amplitudes, [0.25, 0.5, 0.25], rtol=1e-15)
    np.testing.assert_allclose(near.times, [0.0, 1.0, 2.0], rtol=1e-13)
    apart = convolve(Shaper(half, [0.0, 1.0]), Shaper(half, [0.0, 1.0 + 1e-9]))
    assert apart.times.size == 4


def test_residual_is_multiplicative_under_convolution():
    a, b = zvd(3.0, 0.05), ei(11.0, 0.2)
    w = np.linspace(0.0, 40.0, 401)
    for zeta in (0.0, 0.1):
        np.testing.assert_allclose(
            residual(convolve(a, b), w, zeta),
            residual(a, w, zeta) * residual(b, w, zeta),
            rtol=1e-9,
            atol=1e-15,
        )


def test_residual_matches_eq_6_to_8():
    s = convolve(ei(2.0, 0.1), zv(7.0, 0.02))
    w = np.linspace(0.1, 20.0, 57)
    zeta = 0.07
    wd_t = np.outer(w * math.sqrt(1 - zeta**2), s.times)
    decay = np.exp(zeta * np.outer(w, s.times))
    r = (decay * np.cos(wd_t)) @ s.amplitudes
    i = (decay * np.sin(wd_t)) @ s.amplitudes
    v = np.exp(-zeta * w * s.duration) * np.hypot(r, i)
    np.testing.assert_allclose(residual(s, w, zeta), v, rtol=1e-12)


def test_residual_vectorises_and_broadcasts():
    s = zvd(4.0, 0.1)
    w = np.linspace(0.0, 10.0, 3)[:, None]
    z = np.array([0.0, 0.1, 0.2, 0.5])
    v = residual(s, w, z)
    assert v.shape == (3, 4)
    assert v[0, 0] == pytest.approx(1.0)
    for i, j in np.ndindex(v.shape):
        assert v[i, j] == pytest.approx(residual(s, w[i, 0], z[j]), rel=1e-14)
    assert np.ndim(residual(s, 4.0, 0.1)) == 0
    unshaped = Shaper(np.array([1.0]), np.array([0.0]))
    np.testing.assert_allclose(residual(unshaped, np.linspace(0, 50, 11), 0.2), 1.0)


def test_shaper_is_frozen_and_read_only():
    s = zv(1.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.times = np.array([0.0, 1.0])
    with pytest.raises(ValueError):
        s.amplitudes[0] = 1.0


@pytest.mark.parametrize("design", [zv, zvd, ei])
@pytest.mark.parametrize(
    "omega, zeta, name",
    [
        (0.0, 0.1, "omega"),
        (-1.0, 0.1, "omega"),
        (math.nan, 0.1, "omega"),
        (math.inf, 0.1, "omega"),
        (1.0, 1.0, "zeta"),
        (1.0, 1.5, "zeta"),
        (1.0, -0.01, "zeta"),
        (1.0, math.nan, "zeta"),
    ],
)
def test_bad_mode_raises(design, omega, zeta, name):
    with pytest.raises(ValueError, match=name):
        design(omega, zeta)


@pytest.mark.parametrize("vtol", [0.0, 1.0, -0.1, math.nan])
def test_bad_vtol_raises(vtol):
    with pytest.raises(ValueError, match="vtol"):
        ei(1.0, 0.1, vtol)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: multi_mode("zvdd", [1.0], 0.0), "kind"),
        (lambda: multi_mode("zv", [], 0.0), "omegas"),
        (lambda: multi_mode("zv", [1.0, -2.0], 0.0), "omega"),
        (lambda: residual(zv(1.0, 0.0), [1.0, -1.0], 0.0), "omega"),
        (lambda: residual(zv(1.0, 0.0), math.nan, 0.0), "omega"),
        (lambda: residual(zv(1.0, 0.0), 1.0, 1.0), "zeta"),
        (lambda: convolve(), "shapers"),
        (lambda: Shaper([0.5, 0.6], [0.0, 1.0]), "amplitudes"),
        (lambda: Shaper([0.5, 0.5], [0.1, 1.0]), "times"),
        (lambda: Shaper([0.5, 0.5], [0.0, 0.0]), "times"),
        (lambda: Shaper([0.5, 0.5], [0.0, 1.0, 2.0]), "times"),
        (lambda: Shaper([], []), "amplitudes"),
    ],
)
def test_bad_arguments_raise(call, name):
    with pytest.raises(ValueError, match=name):
        call()
