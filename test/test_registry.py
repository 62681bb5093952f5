"""Every registered method passes the same contract: parametrised over the registry."""

import os

import installed
import numpy as np
import pytest

from shaped_cmd_ros.config import ConfigError, ShaperConfig, load_params_file
from shaped_cmd_ros.planners import METHODS, REGISTRY, make_planner
from shaped_cmd_ros.planners.registry import OPTIONS, taking

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
VALUES = load_params_file(QUINTUPLE, 'shaper')
CFG = ShaperConfig.from_values(VALUES)
LIMIT = 1.0 + 1e-9
#: A value away from the default for each option, valid for a method that takes it.
SET = {'command_length': 1.5, 'minimum_time': True, 'frequency_tolerance': 0.05,
       'damping_tolerance': 0.01, 'residual_tolerance': 0.04, 'derivative_modes': [1],
       'extra_frequencies': [5.0], 'max_jerk': 20.0}


def dense(move, t0=0.0):
    t = np.linspace(t0, move.duration, 40001)
    return t, *move.sample(t)


@pytest.fixture(scope='module', params=METHODS)
def planner(request):
    """Return each registered method's planner for the quintuple rig."""
    return make_planner(CFG.for_method(request.param))


def test_the_registry_names_every_method_once_and_the_config_reads_it():
    assert list(REGISTRY) == list(METHODS) and len(set(METHODS)) == len(METHODS)
    assert {'pic', 'wic', 'torb', 'zv', 'zvd', 'ei', 'ruckig'} <= set(METHODS)
    assert set(SET) == OPTIONS  # every option has a test value here


def test_a_planned_move_is_rest_to_rest_within_the_limits(planner):
    assert planner.method in REGISTRY
    assert planner.command_length > 0.0 and 0.0 < planner.cruise_velocity <= CFG.max_velocity
    move = planner.plan(0.0, 0.55)
    t, p, v, a = dense(move)
    assert (p[0], v[0]) == (0.0, 0.0) and (p[-1], v[-1], a[-1]) == (0.55, 0.0, 0.0)
    assert np.max(np.abs(v)) <= CFG.max_velocity * LIMIT
    assert np.max(np.abs(a)) <= CFG.max_acceleration * LIMIT
    # The closed-form sums meet the goal to rounding inside a staircase, exactly at the end.
    assert move.extent() == pytest.approx((0.0, 0.55), abs=1e-12)


@pytest.mark.parametrize('when', [0.2, 0.5, 0.8])
def test_retarget_and_stop_keep_the_move_continuous_and_end_at_rest(planner, when):
    first = planner.plan(0.0, 0.55)
    t0 = when * first.duration
    for new in (planner.retarget(first, t0, -0.3), planner.stop(first, t0)):
        t, p, v, a = dense(new)
        kept = t <= t0
        np.testing.assert_allclose(p[kept], first.sample(t[kept])[0], rtol=0, atol=1e-12)
        assert new.end_velocity == pytest.approx(0.0, abs=1e-9)
        assert np.max(np.abs(v)) <= CFG.max_velocity * LIMIT
        assert np.max(np.abs(a)) <= CFG.max_acceleration * LIMIT
        # No jump in position or velocity: the steps between dense samples are bounded.
        h = t[1] - t[0]
        assert np.max(np.abs(np.diff(p))) <= CFG.max_velocity * h * LIMIT
        assert np.max(np.abs(np.diff(v))) <= CFG.max_acceleration * h * LIMIT
    assert planner.retarget(first, t0, -0.3).end_position == -0.3


@pytest.mark.parametrize('option', sorted(OPTIONS))
def test_an_option_the_method_ignores_is_an_error(option):
    for method in METHODS:
        values = {**VALUES, 'method': method, option: SET[option]}
        if method in taking(option):
            continue
        with pytest.raises(ConfigError, match=f"is not used by method '{method}'") as info:
            ShaperConfig.from_values(values)
        assert info.value.name == option
