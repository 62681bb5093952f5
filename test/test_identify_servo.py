"""Identification of the servo-driven crane of config/servo_pendulum.yaml from a test move.

The record comes from the coupled plant model (:mod:`shaped_cmd_ros.plant.drive`): a
small TORB test move, the trolley creeping on towards the goal after the setpoint stopped
(the servo is soft against 5.5 t) and swinging with the payload for good, the angles with
the sensor noise and quantisation of test_identify.py. The truth is the closed loop's
linear swing mode (:meth:`Plant.modes`), 2.8 % below the pendulum formula.
"""

import numpy as np
import pytest
from test_identify import sensed

from shaped_cmd_ros.config import PlantConfig, ShaperConfig, load_params_file
from shaped_cmd_ros.identify import Record, identify
from shaped_cmd_ros.planners.torb import TorbPlanner
from shaped_cmd_ros.plant.drive import plant_from_config
from shaped_cmd_ros.plant.pendulum import split_state

CONFIG = 'config/servo_pendulum.yaml'
TEST_MOVE = 0.2  # [m]
FREE = 20.0  # free response recorded after the move [s], about three swing periods
RATE = 1000.0  # [Hz], as plant_node publishes
FREQUENCY_TOLERANCE = 2e-3  # relative, against the closed loop's linear mode
# Absolute, about 4 % of the mode's 0.0115: the worst of 5 noise seeds and the three
# record starts below was 1.0e-4.
DAMPING_TOLERANCE = 5e-4


@pytest.fixture(scope='module')
def crane():
    """Return the plant, the test move's duration, and its record (t, trolley, theta)."""
    plant = plant_from_config(PlantConfig.from_values(load_params_file(CONFIG, 'plant')))
    shaper = ShaperConfig.from_values(load_params_file(CONFIG, 'shaper'))
    move = TorbPlanner('torb', shaper.max_velocity, shaper.max_acceleration).plan(
        0.0, TEST_MOVE)
    t = np.arange(0.0, move.duration + FREE, 1.0 / RATE)
    x, _, theta, _ = split_state(plant.pendulum, plant.simulate(t, *move.sample(t)))
    return plant, move.duration, (t, x, theta)


def swing_mode(plant):
    modes = plant.modes()
    k = int(np.flatnonzero(modes.oscillatory)[0])
    return modes.omega[k], modes.zeta[k]


def test_the_record_is_a_soft_drive_that_creeps(crane):
    """The scenario holds: the trolley is short of the goal at the end of the setpoint."""
    plant, move_time, (t, x, _) = crane
    behind = TEST_MOVE - np.interp(move_time, t, x)
    assert behind > 0.1 * TEST_MOVE  # measured 2.5 cm
    omega, _ = swing_mode(plant)
    assert omega < 0.98 * np.sqrt(9.81 / 12.0)  # the drive shifts the mode


@pytest.mark.parametrize('seed', range(3))
@pytest.mark.parametrize('after', [None, 0.0, 3.0])
def test_servo_swing_mode_from_a_test_move(crane, after, seed):
    """The swing mode within 0.2 % and its damping within 5e-4 of the closed loop's.

    ``after``: the record starts that long after the setpoint stopped (the trolley still
    creeping, then mid free response); None: the whole record, the move included.
    """
    plant, move_time, (t, x, theta) = crane
    inside = t >= (0.0 if after is None else move_time + after)
    record = Record(t[inside], x[inside], sensed(theta[inside], seed))
    result = identify(record)
    omega, zeta = swing_mode(plant)
    assert len(result.confident) == 1
    mode = result.confident[0]
    assert mode.omega == pytest.approx(omega, rel=FREQUENCY_TOLERANCE)
    assert mode.zeta == pytest.approx(zeta, abs=DAMPING_TOLERANCE)
    assert result.frequency_tolerance > 0.0


def test_the_window_starts_where_the_creep_has_died_away(crane):
    """Wherever the record starts before it, the free response is found at the same time.

    The servo's peak acceleration (at TORB's corners, five times the setpoint's) does not
    set the bound, and the trolley's swing with the payload does not count as forcing: a
    record that starts as the setpoint stops, or mid creep, gets the same window as the
    whole record, within a smoothing span (0.05 s), and one that starts later is free
    from its first sample.
    """
    _, move_time, (t, x, theta) = crane
    starts = []
    for begin in (0.0, move_time, move_time + 0.5, move_time + 3.0):
        inside = t >= begin
        record = Record(t[inside], x[inside], sensed(theta[inside], 0))
        starts.append(identify(record).window[0])
    assert move_time < starts[0] < move_time + 2.0  # measured 1.16 s after the move
    np.testing.assert_allclose(starts[1:3], starts[0], atol=0.05)
    assert starts[3] == pytest.approx(move_time + 3.0, abs=1.0 / RATE)
