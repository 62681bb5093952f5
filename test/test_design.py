"""Command length and velocity of the PIC/WIC design, against the paper."""

import numpy as np
import pytest
from families import FAMILY, PIC, WIC
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from shaped_cmd_ros.config import ShaperConfig
from shaped_cmd_ros.design import (
    SPEED_SLACK,
    TAU_FINE_RATIO,
    TAU_RTOL,
    DesignError,
    design_shaped,
    scan_shortest,
    shortest_tau,
    speed_ratio,
    unit_shape,
)
from shaped_cmd_ros.modes import Modes, sloshing_modes
from shaped_cmd_ros.move import ShapedSegment
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.planners.shaped import ShapedPlanner

RIG = Modes([4.71, 10.3, 17.4, 20.9, 30.6], 0.0)
SLOSH = sloshing_modes(0.2, 0.02, 5, zeta=0.01)


def admissible(method, modes, u, a_max, tau):
    """Return True where the design's own test accepts tau (both limits, both segments)."""
    try:
        g = unit_shape(FAMILY[method], modes, tau)
    except ValueError:  # no shape at all at this length
        return False
    return u * g.peak() / tau <= a_max and speed_ratio(g) <= 1.0 + SPEED_SLACK


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_shortest_tau_is_the_smallest_admissible(method):
    """Within a_max; 1e-4 shorter is not; and no shorter tau is admissible on a fine scan."""
    u, a_max = 0.3, 0.9
    tau = shortest_tau(FAMILY[method], RIG, u, a_max)
    assert u * unit_shape(FAMILY[method], RIG, tau).peak() / tau <= a_max
    shorter = tau * (1 - 1e-4)
    assert u * unit_shape(FAMILY[method], RIG, shorter).peak() / shorter > a_max
    for t in np.arange(u / a_max, tau * (1 - 1e-4), 0.002 * tau):
        assert not admissible(method, RIG, u, a_max, t)


@pytest.mark.slow
def test_many_modes_no_shorter_length_on_a_fine_scan():
    """30 modes over two decades: a nearly singular square system (condition ~1e17).

    Its feasible lengths come in windows as narrow as 0.2 %: the coarse scan and
    bisection alone return 21.24 s, where 17.77 s is feasible. With the fine scan below
    the result, no length of the 0.2 % grid from U / a_max up is admissible.
    """
    modes = Modes(np.geomspace(1.0, 100.0, 30), 0.02)
    u, a_max = 0.3, 0.9
    tau = shortest_tau(WIC, modes, u, a_max)
    assert admissible('wic', modes, u, a_max, tau)
    coarse = scan_shortest(lambda t: admissible('wic', modes, u, a_max, t) or None,
                           u / a_max, 60.0, TAU_RTOL)[0]
    assert tau < 0.9 * coarse
    grid = u / a_max * TAU_FINE_RATIO ** np.arange(1, 4000)
    for t in grid[grid < tau * (1 - TAU_RTOL)]:
        assert not admissible('wic', modes, u, a_max, t), t


@pytest.mark.parametrize('method, paper, tol', [('pic', 1.12, 0.03), ('wic', 1.12, 0.01)])
def test_quintuple_pendulum_matches_the_paper(method, paper, tol):
    """Paper Sec. 4.2.2: tau = 1.12 s for both (we get PIC 1.093 s, WIC 1.114 s)."""
    d = design_shaped(FAMILY[method], RIG, 0.3, 0.9)
    assert d.tau == pytest.approx(paper, rel=tol)
    assert d.velocity == pytest.approx(0.3, rel=SPEED_SLACK) and d.peak_acceleration <= 0.9
    assert d.peak_velocity <= 0.3 * (1 + 1e-12)


def test_container_matches_the_paper():
    """Paper Sec. 4.1.2: WIC 0.76 s with five modes; 0.63 s is the one-mode PIC."""
    assert design_shaped(WIC, SLOSH, 0.2, 1.0).tau == pytest.approx(0.76, rel=0.015)
    one = Modes(SLOSH.omega[:1], 0.01)
    assert design_shaped(PIC, one, 0.2, 1.0).tau == pytest.approx(0.63, rel=0.01)


def test_explicit_length_too_short_names_the_shortest():
    shortest = design_shaped(PIC, RIG, 0.3, 0.9).tau
    with pytest.raises(DesignError, match=f'shortest admissible command_length is '
                                          f'{shortest:.4f} s'):
        design_shaped(PIC, RIG, 0.3, 0.9, command_length=1.0)


def test_explicit_length_keeps_velocity_within_limit():
    """At tau = 3 s the PIC's velocity overshoots U by 1e-4: U is lowered to compensate."""
    d = design_shaped(PIC, RIG, 0.3, 0.9, command_length=3.0)
    assert d.tau == 3.0
    assert d.velocity < 0.3
    assert d.peak_velocity <= 0.3 * (1 + 1e-9)
    assert d.peak_acceleration <= 0.9


# Limits on the continuous move: the extrema below are located to 1e-12 in s, so their
# values to ~1e-20 relative; the designs lower U by the overshoot they measure (to the
# 1e-10 of Shape.extrema), so 1e-9 covers both.
LIMIT = 1.0 + 1e-9


def exact_extrema(func, points=4001):
    """Return (min, max) of ``func`` over [0, 1], independently of Shape.extrema.

    A uniform grid brackets every local extremum, each refined by a bounded search.
    """
    s = np.linspace(0.0, 1.0, points)
    out = []
    for sign in (-1.0, 1.0):
        y = sign * func(s)
        best = float(np.max(y))
        peaks = np.flatnonzero((y[1:-1] >= y[:-2]) & (y[1:-1] >= y[2:])) + 1
        for k in peaks:
            res = minimize_scalar(lambda x, c=sign: -c * float(func(np.array([x]))[0]),
                                  bounds=(s[k - 1], s[k + 1]), method='bounded',
                                  options={'xatol': 1e-12})
            best = max(best, -res.fun)
        out.append(sign * best)
    return tuple(out)


def move_extrema(move):
    """Return (max |v|, max |a|) of a move, exact on each shaped segment."""
    speed, accel = 0.0, 0.0
    for seg, (_, v0) in zip(move.segments, move.state, strict=False):
        if isinstance(seg, ShapedSegment):
            low, high = exact_extrema(lambda s, g=seg.shape: g(s, -1))
            speed = max(speed, abs(v0 + seg.dv * low), abs(v0 + seg.dv * high))
            g_low, g_high = exact_extrema(seg.shape)
            accel = max(accel, abs(seg.dv) / seg.duration * max(-g_low, g_high))
        else:
            assert seg.coeffs == (0.0,)  # cruise or rest
            speed = max(speed, abs(v0))
    return speed, accel


def planned(d):
    return ShapedPlanner(d.method, d.shape, d.tau, d.velocity)


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_decelerate_segment_stays_within_max_velocity(method):
    """A shape with G < 0 would overshoot in the decelerate segment, U (1 - G).

    Three modes, two of them 1 % apart (damping 0.05 for the pic, 0.2 for the wic): the
    shortest length by |G| <= 1 alone reached 1.09 and 1.11 x max_velocity there.
    """
    modes = Modes([1.0, 1.01, 3.0], 0.05 if method == 'pic' else 0.2)
    d = design_shaped(FAMILY[method], modes, 0.4, 4.6)
    low, high = exact_extrema(lambda s: d.shape(s, -1))
    assert low >= -1e-9 and high <= 1.0 + 1e-9
    speed, accel = move_extrema(planned(d).plan(0.0, 10.0))
    assert speed <= 0.4 * LIMIT and accel <= 4.6 * LIMIT
    assert speed == pytest.approx(0.4, rel=1e-9)


def test_explicit_length_whose_velocity_dips_below_zero_lowers_the_velocity():
    """At tau = 5.75 s this PIC's G spans [-0.138, 1.036]: U = v_max / (1 - min G).

    The decelerate segment (up to U (1 - min G)) then reaches max_velocity and the
    accelerate one (up to U max G) stays below it. (An undamped PIC is symmetric, max G =
    1 - min G, so damped modes tell the two bounds apart.)
    """
    modes = Modes([1.0, 1.01, 3.0], 0.05)
    d = design_shaped(PIC, modes, 0.4, 4.6, command_length=5.75)
    low, high = exact_extrema(lambda s: d.shape(s, -1))
    assert low < -0.1 and 1.0 < high < 1.0 - low - 0.05
    assert d.velocity == pytest.approx(0.4 / (1.0 - low), rel=1e-9)
    assert speed_ratio(d.shape) == pytest.approx(1.0 - low, rel=1e-12)
    move = planned(d).plan(0.0, 10.0)
    speed, accel = move_extrema(move)
    assert speed == pytest.approx(0.4, rel=1e-9) and speed <= 0.4 * LIMIT
    assert accel <= 4.6 * LIMIT
    assert move_extrema(type(move).of(0.0, 0.0, move.segments[:1]))[0] < 0.4 * 0.95


def test_retargeting_keeps_the_velocity_between_the_cruise_velocities():
    """With 0 <= G <= 1 the change V0 -> V1 passes V0 + (V1 - V0) G: between the two."""
    modes = Modes([1.0, 1.01, 3.0], 0.05)
    pl = planned(design_shaped(PIC, modes, 0.4, 4.6))
    first = pl.plan(0.0, 10.0)
    cruise = first.starts[1] + 1.0
    for goal in (6.0, 4.5, 12.0):  # slower, slower still, then the same speed longer
        move = pl.retarget(first, cruise, goal)
        speed, _ = move_extrema(move)
        assert speed <= 0.4 * LIMIT
        for seg, (_, v0), (_, v1) in zip(move.segments, move.state, move.state[1:],
                                         strict=False):
            if isinstance(seg, ShapedSegment):
                t = np.linspace(0.0, seg.duration, 2001)
                v = v0 + seg.kinematics(t)[1]
                assert np.all(v >= min(v0, v1) - 1e-9) and np.all(v <= max(v0, v1) + 1e-9)


# 1-6 modes, each 10-150 % above the last, the second possibly 0.3-5 % above the first.
clustered = st.tuples(st.floats(0.8, 5.0), st.lists(st.floats(0.1, 1.5), max_size=5),
                      st.floats(0.003, 0.05), st.booleans())


def cluster_modes(draw):
    """Return the ascending frequencies [rad/s] of a ``clustered`` draw."""
    low, steps, gap, pair = draw
    omega = list(low * np.cumprod([1.0] + [1.0 + r for r in steps]))
    if pair and len(omega) > 1:
        omega[1] = omega[0] * (1.0 + gap)
    return omega


@pytest.mark.slow
@settings(max_examples=30, deadline=None, derandomize=True)
@given(clustered, st.floats(0.0, 0.3), st.sampled_from(['pic', 'wic']),
       st.sampled_from(['shortest', 'length', 'minimum_time', 'band', 'derivative',
                        'extra']),
       st.floats(0.1, 1.0), st.floats(0.5, 5.0), st.floats(1.0, 2.5),
       st.floats(-5.0, 5.0), st.floats(0.0, 1.0), st.floats(-5.0, 5.0))
def test_every_design_keeps_the_move_within_both_limits(
        modes, zeta, method, kind, v_max, a_max, stretch, distance, when, goal):
    """|v| <= max_velocity and |a| <= max_acceleration on the continuous move (1e-9).

    Random modes (1-6, damping 0-0.3, possibly a pair 0.3-5 % apart), limits, design
    kinds, a move and a retarget of it at a random time; a refusal (DesignError) is an
    answer too, but no design may exceed a limit.
    """
    omega = cluster_modes(modes)
    if kind == 'band':
        omega = omega[:3]  # the band LP's time grows with the modes
    values = {'natural_frequencies': omega, 'damping_ratios': [zeta], 'method': method,
              'max_velocity': v_max, 'max_acceleration': a_max,
              'minimum_time': kind == 'minimum_time',
              'frequency_tolerance': 0.1 if kind == 'band' else 0.0,
              'derivative_modes': [1] if kind == 'derivative' else [],
              'extra_frequencies': [1.1 * omega[0]] if kind == 'extra' else []}
    try:
        if kind == 'length':
            shortest = make_planner(ShaperConfig.from_values(values)).tau
            values['command_length'] = stretch * shortest
        pl = make_planner(ShaperConfig.from_values(values))
    except DesignError:
        return
    move = pl.plan(0.0, distance)
    speed, accel = move_extrema(move)
    assert speed <= v_max * LIMIT and accel <= a_max * LIMIT
    move = pl.retarget(move, when * move.duration, goal)
    speed, accel = move_extrema(move)
    assert speed <= v_max * LIMIT and accel <= a_max * LIMIT


def test_derivative_constraints_grow_the_basis_and_the_length():
    plain = design_shaped(PIC, RIG, 0.3, 0.9)
    robust = design_shaped(PIC, RIG, 0.3, 0.9, derivative_modes=Modes([4.71]))
    assert robust.shape.basis.size == plain.shape.basis.size + 2
    assert robust.tau > plain.tau


def test_unreachable_acceleration_is_an_error():
    with pytest.raises(DesignError, match='max_command_length 60 s is not above U / a_max'):
        shortest_tau(PIC, RIG, 0.3, 1e-7)
    with pytest.raises(DesignError, match='no command length up to max_command_length 2 s'):
        shortest_tau(PIC, RIG, 0.3, 0.2, max_command_length=2.0)


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_a_very_low_mode_is_refused_quickly_with_the_way_out(method):
    """0.001 rad/s needs about 3300 s: refused within max_command_length (60 s)."""
    with pytest.raises(DesignError, match='raise max_command_length'):
        design_shaped(FAMILY[method], Modes([0.001]), 0.3, 0.9)
    # The way out works: with max_command_length above its length, it designs.
    long_enough = design_shaped(FAMILY[method], Modes([0.01]), 0.3, 0.9, max_command_length=600.0)
    assert 60.0 < long_enough.tau <= 600.0
    with pytest.raises(DesignError, match='exceeds max_command_length'):
        design_shaped(FAMILY[method], RIG, 0.3, 0.9, command_length=70.0)
