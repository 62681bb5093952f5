"""Moves as trajectory points under joint_trajectory_controller's quintic interpolation."""

import os

import installed
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.config import ShaperConfig, load_params_file
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.trajectory import joint_points, point_times, points, quintic_sample

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
CFG = ShaperConfig.from_values(load_params_file(QUINTUPLE, 'shaper'), any_method=True)
#: A rate [Hz] at which the quintic spline reproduces the quintuple rig's PIC and WIC
#: moves to 1e-6 m (README; measured 4.0e-7 and 1.7e-7 m), and one at which it does not
#: (2.1e-5 and 1.0e-5 m).
COARSEST, TOO_COARSE = 20.0, 10.0


def error(move, rate):
    """Return the largest |position error| [m] of the spline against the exact move."""
    t = np.linspace(0.0, move.duration, 40001)
    tp, p, v, a = points(move, rate)
    return float(np.max(np.abs(quintic_sample(tp, p, v, a, t)[0] - move.sample(t)[0])))


@pytest.mark.parametrize('method', ['torb', 'zvd', 'ruckig'])
def test_polynomial_moves_need_only_their_segment_ends(method):
    cfg = CFG.for_method(method)
    if method == 'ruckig':
        cfg = ShaperConfig.from_values({**CFG.__dict__, 'method': 'ruckig', 'max_jerk': 5.0})
    move = make_planner(cfg).plan(0.0, 3.0)
    tp = points(move, 500.0)[0]
    # No points but the boundaries, doubled where the acceleration steps.
    assert set(move.starts) <= set(tp) and tp.size <= 2 * move.starts.size
    assert error(move, 500.0) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_shaped_moves_to_a_micrometre_at_the_coarsest_rate(method):
    move = make_planner(CFG.for_method(method)).plan(0.0, 0.55)
    print(f'{method}: ' + ', '.join(f'{r:g} Hz {error(move, r):.1e} m'
                                    for r in (500, 100, 50, 20, 10)))
    assert error(move, COARSEST) < 1e-6
    assert error(move, TOO_COARSE) > 1e-6  # the claim is near the edge


def test_a_long_cruise_adds_no_points():
    pl = make_planner(CFG)
    short, long = points(pl.plan(0.0, 1.0), 500.0)[0], points(pl.plan(0.0, 1000.0), 500.0)[0]
    assert short.size == long.size


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), min_size=2,
                max_size=6), st.floats(0.05, 2.0))
def test_the_spline_meets_its_points_and_is_a_quintic_hermite(data, h):
    p, v, a = (np.array(x) for x in zip(*data, strict=True))
    tp = np.arange(p.size) * h
    at = quintic_sample(tp, p, v, a, tp)
    for got, want in zip(at, (p, v, a), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * (1 + 1 / h ** 2))
    # A quintic's own samples are reproduced everywhere in between.
    c = np.polynomial.Polynomial(np.arange(1.0, 7.0) / 7.0)
    x = np.linspace(0.0, 2.0, 5)
    t = np.linspace(0.0, 2.0, 101)
    got = quintic_sample(x, c(x), c.deriv()(x), c.deriv(2)(x), t)[0]
    np.testing.assert_allclose(got, c(t), rtol=0, atol=1e-12)


def test_joint_points_share_every_joints_points_and_sample_each_exactly():
    x = make_planner(CFG).plan(0.0, 0.55)
    y = make_planner(CFG.for_method('torb')).plan(0.2, -0.3)  # ends earlier, then rests
    tp, p, v, a = joint_points((x, y), 50.0)
    assert p.shape == v.shape == a.shape == (tp.size, 2)
    for i, move in enumerate((x, y)):
        assert set(point_times(move, 50.0)) <= set(tp)
        for got, want in zip((p[:, i], v[:, i], a[:, i]), move.sample(tp), strict=True):
            np.testing.assert_array_equal(got, want)
    # One joint alone: the points of points().
    for got, want in zip(joint_points((x,), 50.0), points(x, 50.0), strict=True):
        np.testing.assert_array_equal(np.squeeze(got), want)
    # The extra points of the other joint leave each one's interpolation as good as alone.
    t = np.linspace(0.0, max(x.duration, y.duration), 20001)
    for i, move in enumerate((x, y)):
        got = quintic_sample(tp, p[:, i], v[:, i], a[:, i], t)[0]
        alone = quintic_sample(*points(move, 50.0), t)[0]
        exact = move.sample(t)[0]
        assert np.max(np.abs(got - exact)) <= np.max(np.abs(alone - exact)) + 1e-12
