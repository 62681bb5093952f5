"""Excess-term designs by LP: minimum time with exact zeros, and the robust spec.

Every claim is checked with evaluators that the designs do not use: the composite
quadrature of :func:`shaped_cmd_ros.residual.continuous_residual` for residuals, the
bounded search of :meth:`Shape.peak` and dense sampling for peaks, and plain dense grids
for the band maxima that the designs locate by zooming.
"""

import functools

import numpy as np
import pytest
from families import FAMILY, PIC, WIC
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros import optimal
from shaped_cmd_ros.commands.impulse import multi_mode, zvd
from shaped_cmd_ros.commands.impulse import residual as shaper_residual
from shaped_cmd_ros.commands.shape import normalised_amplitude, residual_rows
from shaped_cmd_ros.design import DesignError, design_shaped
from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.optimal import band
from shaped_cmd_ros.residual import continuous_residual
from shaped_cmd_ros.residual import residual as sampled_residual

# The five-pendulum rig of Alshaya and Alhazza (2022), Table 1.
QUINTUPLE = Modes([4.71, 10.3, 17.4, 20.9, 30.6], 0.0)
V_MAX, A_MAX = 0.3, 0.9

# Residual of an exact zero, independently evaluated: rounding of the quadrature.
ZERO = 1e-9
# Peaks: Shape.peak locates its maximum to 1e-10 in s, so the value to ~1e-18.
PEAK = 1e-9
# Velocity: U is lowered by at most lp.VELOCITY_SLACK.
SPEED = 1e-6
# A residual claim: the design verifies it to its zoom's ~1e-10; the independent
# quadrature agrees with the design's rows to ~1e-13.
CLAIM = 1e-9


@functools.cache
def plain(method, modes=QUINTUPLE, v_max=V_MAX, a_max=A_MAX):
    return design_shaped(FAMILY[method], modes, v_max, a_max)


@functools.cache
def fastest(method, modes=QUINTUPLE, v_max=V_MAX, a_max=A_MAX, excess=None):
    return optimal.minimum_time(FAMILY[method], modes, v_max, a_max, excess=excess)


@functools.cache
def spec(method, frequency_tolerance, residual_tolerance):
    return optimal.robust(FAMILY[method], QUINTUPLE, V_MAX, A_MAX, frequency_tolerance,
                          residual_tolerance)


def acceleration(design):
    """Return f(t) [m/s^2] of the accelerate segment, vectorised."""
    return lambda t: design.velocity / design.tau * design.shape(np.asarray(t) / design.tau)


def independent_residual(design, modes):
    return continuous_residual(acceleration(design), design.tau, modes, design.velocity)


def band_residual(design, omega, zeta):
    """Return the residual over U / omega at each of the distinct frequencies ``omega``."""
    order = np.argsort(omega)
    z = residual_rows(design.shape.basis, Modes(omega[order], zeta), design.tau)
    out = np.empty(len(omega))
    out[order] = normalised_amplitude(z @ design.shape.coefficients, zeta)
    return out


def assert_segment_limits(design, v_max, a_max):
    """Assert ends at rest, the unit integral and peaks within the limits (two ways)."""
    g = design.shape
    scale = g.peak()
    assert np.all(np.abs(g(np.array([0.0, 1.0]))) <= 1e-9 * scale)
    assert np.all(np.abs(g(np.array([0.0, 1.0]), 1)) <= 1e-8 * scale)
    assert g(np.array([1.0]), -1)[0] == pytest.approx(1.0, abs=1e-12)
    assert design.peak_acceleration <= a_max * (1 + PEAK)
    t = np.linspace(0.0, design.tau, 100_001)
    assert np.max(np.abs(acceleration(design)(t))) <= a_max * (1 + PEAK)
    assert design.velocity == pytest.approx(v_max, rel=SPEED)
    assert design.peak_velocity <= v_max * (1 + 1e-12)


# ---------------------------------------------------------------- building blocks


def test_polygon_is_inside_the_circle_and_around_its_inner_polygon():
    u = band.polygon_directions(16)
    x = np.random.default_rng(0).standard_normal((10_000, 2))
    support = np.max(np.abs(x @ u.T), axis=1)
    norm = np.linalg.norm(x, axis=1)
    assert np.all(support <= norm * (1 + 1e-15))
    assert np.all(support >= norm * np.cos(np.pi / 32) * (1 - 1e-15))


@pytest.mark.parametrize('zeta', [0.0, 0.05, 0.4])
def test_amplitude_map_is_the_normalised_amplitude(zeta):
    z = np.random.default_rng(1).standard_normal((100, 2)) @ np.array([1.0, 1j])
    m = band.amplitude_map(zeta)
    np.testing.assert_allclose(np.linalg.norm(m @ np.array([z.real, z.imag]), axis=0),
                               normalised_amplitude(z, zeta), rtol=1e-14)


@pytest.mark.slow
def test_band_maxima_match_a_dense_grid():
    design = spec('pic', 0.1, 0.05)
    for w, z in zip(QUINTUPLE.omega, QUINTUPLE.zeta, strict=True):
        at, value = band.band_maxima(design.shape, design.tau, 0.9 * w, 1.1 * w, z, 200)
        dense = band_residual(design, np.linspace(0.9 * w, 1.1 * w, 40_001), z)
        # Zooming lands on the maxima: never below the dense grid, above it by no more
        # than the grid's own miss (quadratic in its spacing).
        assert np.max(value) >= np.max(dense) * (1 - 1e-12)
        assert np.max(value) <= np.max(dense) * (1 + 1e-6)
        np.testing.assert_allclose(band_residual(design, at, z), value, rtol=1e-12)


def test_invalid_arguments():
    with pytest.raises(DesignError, match='excess'):
        optimal.minimum_time(WIC, QUINTUPLE, V_MAX, A_MAX, excess=3)
    with pytest.raises(DesignError, match='max_acceleration'):
        optimal.minimum_time(PIC, QUINTUPLE, V_MAX, 0.0)
    with pytest.raises(DesignError, match='frequency_tolerance'):
        optimal.robust(PIC, QUINTUPLE, V_MAX, A_MAX, 1.0, 0.05)
    with pytest.raises(DesignError, match='residual_tolerance'):
        optimal.robust(PIC, QUINTUPLE, V_MAX, A_MAX, 0.1, 0.0)


# ---------------------------------------------------------------- minimum time


@pytest.mark.parametrize('method, tau', [('pic', 1.0430), ('wic', 1.0663)])
def test_minimum_time_quintuple(method, tau):
    design = fastest(method)
    # Measured: PIC 1.0430 s against the square design's 1.0932 s (4.6 % faster), WIC
    # 1.0663 s against 1.1140 s (4.3 %); the rigid-body bound U / a_max is 0.333 s.
    assert design.tau == pytest.approx(tau, rel=1e-3)
    assert V_MAX / A_MAX <= design.tau < plain(method).tau * (1 - 0.04)
    assert np.all(independent_residual(design, QUINTUPLE) <= ZERO)
    assert_segment_limits(design, V_MAX, A_MAX)


def test_minimum_time_without_excess_is_the_square_design():
    # The LP has a single feasible shape then; tau agrees to both resolutions (1e-5).
    for method in ('pic', 'wic'):
        assert fastest(method, excess=0).tau == pytest.approx(plain(method).tau, rel=3e-5)


def test_more_excess_is_faster():
    # The bases are nested, so tau cannot grow (to the 1e-5 resolution) with the excess.
    taus = [fastest('pic', excess=k).tau for k in (0, 4, 8)]
    assert taus[0] > taus[1] > taus[2]


def test_minimum_time_with_derivative_constraints():
    first = Modes(QUINTUPLE.omega[:1], 0.0)
    design = optimal.minimum_time(PIC, QUINTUPLE, V_MAX, A_MAX, derivative_modes=first)
    assert np.all(independent_residual(design, QUINTUPLE) <= ZERO)
    assert_segment_limits(design, V_MAX, A_MAX)
    assert design.tau < design_shaped(PIC, QUINTUPLE, V_MAX, A_MAX,
                                      derivative_modes=first).tau
    # Zero slope: a 1e-3 frequency error leaves O(1e-6) in the first mode, where the
    # design without the derivative rows leaves O(1e-3).
    off = Modes(QUINTUPLE.omega[:1] * (1 + 1e-3), 0.0)
    assert independent_residual(design, off)[0] < 1e-5
    assert independent_residual(fastest('pic'), off)[0] > 1e-4


separated = st.lists(st.floats(2.0, 40.0), min_size=1, max_size=3).filter(
    lambda w: len(w) == 1 or np.min(np.diff(np.sort(w)) / np.sort(w)[1:]) > 0.15)


@pytest.mark.slow
@settings(max_examples=4, deadline=None, derandomize=True)
@given(separated, st.floats(0.0, 0.1), st.sampled_from(['pic', 'wic']),
       st.floats(0.1, 1.0), st.floats(0.5, 5.0))
def test_minimum_time_random_modes(omega, zeta, method, v_max, a_max):
    modes = Modes(omega, zeta)
    design = fastest(method, modes, v_max, a_max)
    assert v_max / a_max <= design.tau < plain(method, modes, v_max, a_max).tau
    assert np.all(independent_residual(design, modes) <= ZERO)
    assert_segment_limits(design, v_max, a_max)


# ---------------------------------------------------------------- robust


def assert_spec(design, modes, frequency_tolerance, residual_tolerance):
    """Assert the residual within the tolerance all over every band (two evaluators)."""
    for w, z in zip(modes.omega, modes.zeta, strict=True):
        band = np.linspace(w * (1 - frequency_tolerance), w * (1 + frequency_tolerance), 4001)
        values = band_residual(design, band, z)
        assert np.max(values) <= residual_tolerance * (1 + CLAIM)
        # The independent quadrature at the worst grid points and at the edges.
        worst = np.unique(np.concatenate([band[np.argsort(values)[-3:]], band[[0, -1]]]))
        check = continuous_residual(acceleration(design), design.tau, Modes(worst, z),
                                    design.velocity)
        np.testing.assert_allclose(check, band_residual(design, worst, z), atol=1e-12)
        assert np.all(check <= residual_tolerance * (1 + CLAIM))


@pytest.mark.slow
@pytest.mark.parametrize('method, tau', [('pic', 1.6627), ('wic', 1.7099)])
def test_robust_quintuple(method, tau):
    design = spec(method, 0.1, 0.05)
    # Measured: PIC 1.6627 s, WIC 1.7099 s for +-10 % at 5 %; the square designs take
    # 1.0932 s and 1.1140 s and leave 13 % (first mode) to 62 % and 70 % (fifth mode)
    # somewhere in those bands.
    assert design.tau == pytest.approx(tau, rel=1e-3)
    assert design.tau > plain(method).tau
    assert_spec(design, QUINTUPLE, 0.1, 0.05)
    assert_segment_limits(design, V_MAX, A_MAX)
    for w in QUINTUPLE.omega:
        band = np.linspace(0.9 * w, 1.1 * w, 401)
        assert np.max(band_residual(plain(method), band, 0.0)) > 0.05


@pytest.mark.slow
def test_tighter_spec_is_longer():
    # Measured: +-10 % at 5 % 1.663 s, +-10 % at 2 % 1.923 s, +-20.06 % at 5 % 1.926 s.
    base = spec('pic', 0.1, 0.05).tau
    assert spec('pic', 0.1, 0.02).tau > base
    assert spec('pic', ZVD_BAND, 0.05).tau > base
    assert_spec(spec('pic', 0.1, 0.02), QUINTUPLE, 0.1, 0.02)


@pytest.mark.slow
def test_impossible_spec_is_refused():
    # +-80 % reaches down to 0.94 rad/s; the longest length whose bands the grids
    # resolve is 8.2 s, and there the LP proves at least 4 % left.
    with pytest.raises(DesignError, match=r'no command length up to 8.17 s .* at least 0\.04'):
        optimal.robust(PIC, QUINTUPLE, V_MAX, 0.09, 0.8, 1e-4)
    with pytest.raises(DesignError, match='residual_tolerance above that'):
        optimal.robust(WIC, QUINTUPLE, V_MAX, A_MAX, 0.1, 1e-4, max_command_length=2.0)


@pytest.mark.slow
@settings(max_examples=3, deadline=None, derandomize=True)
@given(separated.filter(lambda w: len(w) <= 2), st.floats(0.0, 0.05),
       st.sampled_from(['pic', 'wic']), st.floats(0.03, 0.15), st.floats(0.03, 0.1))
def test_robust_random_modes(omega, zeta, method, frequency_tolerance, residual_tolerance):
    modes = Modes(omega, zeta)
    design = optimal.robust(FAMILY[method], modes, V_MAX, A_MAX, frequency_tolerance,
                            residual_tolerance)
    assert_spec(design, modes, frequency_tolerance, residual_tolerance)
    assert_segment_limits(design, V_MAX, A_MAX)


# ---------------------------------------------------------------- damping band

DAMPED = Modes(QUINTUPLE.omega, 0.05)


def rectangle_worst(design, modes, frequency_tolerance, damping_tolerance, lines=41):
    """Return the worst residual over every mode's (frequency, damping) rectangle.

    ``lines`` damping ratios (the design verifies 13) times 2001 frequencies per mode.
    """
    worst = 0.0
    for w, z in zip(modes.omega, modes.zeta, strict=True):
        omega = (np.linspace(w * (1 - frequency_tolerance), w * (1 + frequency_tolerance),
                             2001) if frequency_tolerance else np.array([w]))
        for zk in np.linspace(max(z - damping_tolerance, 0.0), z + damping_tolerance, lines):
            worst = max(worst, float(np.max(band_residual(design, omega, zk))))
    return worst


@functools.cache
def damped_spec(method, frequency_tolerance, damping_tolerance):
    return optimal.robust(FAMILY[method], DAMPED, V_MAX, A_MAX, frequency_tolerance, 0.05,
                          damping_tolerance=damping_tolerance)


@pytest.mark.slow
@pytest.mark.parametrize('method, frequency_tolerance', [('pic', 0.05), ('wic', 0.05),
                                                         ('pic', 0.0)])
def test_damping_band_holds_over_the_rectangle(method, frequency_tolerance):
    """Keep 5 % over the whole rectangle zeta 0.05 +- 0.05, checked on 41 damping lines.

    Measured (tau [s]): PIC +-5 % 1.4120 against 1.1555 for the nominal damping alone,
    which leaves 17.7 % in the rectangle; PIC with the damping band alone 1.1402.
    """
    design = damped_spec(method, frequency_tolerance, 0.05)
    assert rectangle_worst(design, DAMPED, frequency_tolerance, 0.05) <= 0.05 * (1 + CLAIM)
    assert_segment_limits(design, V_MAX, A_MAX)
    if frequency_tolerance:
        nominal = optimal.robust(FAMILY[method], DAMPED, V_MAX, A_MAX, frequency_tolerance, 0.05)
        assert nominal.tau < design.tau
        assert rectangle_worst(nominal, DAMPED, frequency_tolerance, 0.05, 11) > 0.1


@pytest.mark.slow
def test_damping_band_is_refused_with_its_reason():
    with pytest.raises(DesignError, match=r'\+-0.3 of its damping ratio.*smaller '
                                          r'frequency_tolerance or damping_tolerance'):
        optimal.robust(PIC, DAMPED, V_MAX, A_MAX, 0.1, 0.01, damping_tolerance=0.3,
                       max_command_length=1.5)
    with pytest.raises(DesignError, match='damping_tolerance must satisfy'):
        optimal.robust(PIC, DAMPED, V_MAX, A_MAX, 0.1, 0.05, damping_tolerance=-0.1)


# ---------------------------------------------------------------- against ZVD

# A ZVD-shaped rigid move of the quintuple pendulum: its accelerate part is the pulse
# a_max on [0, U / a_max] convolved with the five ZVD shapers (243 impulses).
ZVD = multi_mode(zvd, QUINTUPLE.omega, 0.0)
PULSE = V_MAX / A_MAX
ZVD_TAU = PULSE + ZVD.duration  # 3.144 s
ZVD_BAND = 0.2006  # its 5 % band, from test_zvd_band


def zvd_worst(scale):
    """Return the worst residual of the ZVD move when every mode is scaled by ``scale``.

    The pulse's factor is ``(exp(lambda T) - 1) / (lambda T)``, |sinc| undamped.
    """
    w = np.multiply.outer(np.atleast_1d(scale), QUINTUPLE.omega)
    return np.max(shaper_residual(ZVD, w, 0.0) * np.abs(np.sinc(w * PULSE / (2 * np.pi))),
                  axis=-1)


def design_worst(design, scale):
    """Return the worst residual of a design when every mode is scaled by ``scale``."""
    scale = np.atleast_1d(scale)
    return np.max([band_residual(design, w * scale, z)
                   for w, z in zip(QUINTUPLE.omega, QUINTUPLE.zeta, strict=True)], axis=0)


def five_percent_band(worst, widest=0.95):
    """Return the largest delta with worst(1 + d) <= 5 % for every |d| <= delta.

    The first crossing on a grid of 5e-4 on each side, refined by bisection; ``widest``
    where there is none.
    """
    sides = []
    for sign in (1.0, -1.0):
        d = np.linspace(0.0, widest, 1901)
        over = worst(1.0 + sign * d) > 0.05
        if not over.any():
            sides.append(widest)
            continue
        lo, hi = d[np.argmax(over) - 1], d[np.argmax(over)]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if worst(1.0 + sign * mid)[0] > 0.05 else (mid, hi)
        sides.append(lo)
    return min(sides)


def test_zvd_band():
    # Measured: 0.2006, limited by the first mode below its frequency (above, the band
    # exceeds +95 %).
    assert five_percent_band(zvd_worst) == pytest.approx(ZVD_BAND, abs=1e-4)
    # The sampled command and the independent evaluator agree at the band's edge.
    dt = 1e-5
    t = np.arange(0.0, ZVD_TAU, dt)
    f = sum(A_MAX * a * ((t >= ti) & (t < ti + PULSE))
            for a, ti in zip(ZVD.amplitudes, ZVD.times, strict=True))
    for scale in (1 - ZVD_BAND, 1.2):
        sampled = sampled_residual(f, dt, QUINTUPLE.scaled(scale), velocity=V_MAX)
        assert np.max(sampled) == pytest.approx(zvd_worst(scale)[0], abs=1e-5)


@pytest.mark.slow
def test_robust_beats_zvd():
    # Same band, faster: +-20.06 % at 5 % takes 1.926 s against ZVD's 3.144 s.
    same_band = spec('pic', ZVD_BAND, 0.05)
    assert same_band.tau < 0.65 * ZVD_TAU
    assert five_percent_band(lambda s: design_worst(same_band, s)) >= ZVD_BAND
    # Same move time, wider band: +-40 % takes 2.673 s (< 3.144 s), its measured 5 %
    # band is 0.400, twice ZVD's (+-45 % takes 2.918 s, +-50 % 3.210 s).
    wide = spec('pic', 0.4, 0.05)
    assert wide.tau < ZVD_TAU
    band = five_percent_band(lambda s: design_worst(wide, s))
    assert band >= 0.4 > 1.9 * ZVD_BAND
    assert np.max(independent_residual(wide, QUINTUPLE.scaled(1 - 0.4))) <= 0.05 * (1 + CLAIM)
