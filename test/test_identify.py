"""Identification of modes from records: the quintuple rig, weak modes, creep, bad records."""

import io
import json

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from shaped_cmd_ros.cli import identify as cli
from shaped_cmd_ros.config import ShaperConfig, load_params_file
from shaped_cmd_ros.identify import IdentifyError, Record, identify, read_csv
from shaped_cmd_ros.planners.torb import TorbPlanner
from shaped_cmd_ros.plant.pendulum import Pendulum, linear_modes, simulate, split_state

# The rig of config/quintuple_pendulum.yaml, with light joint damping. At 1e-4 N m s/rad
# linear_modes' modal damping neglects the coupling of the modes by the damping by at most
# 1.4e-4 in frequency (against the eigenvalues of the damped linear model): well inside the
# 0.1 % that the identification is checked to.
QUINTUPLE = Pendulum((0.21, 0.11, 0.21, 0.11, 0.11), (0.15, 0.15, 0.10, 0.10, 0.10),
                     joint_damping=(1e-4,))
NOISE = np.radians(0.01)  # sensor noise, RMS [rad]
QUANTUM = np.radians(0.001)  # sensor resolution [rad]
RATE = 1000.0  # [Hz], as plant_node publishes
FREQUENCY_TOLERANCE = 1e-3  # relative
DAMPING_TOLERANCE = 0.002  # absolute


def sensed(theta, seed):
    """Return the angles as a sensor reports them: noise, then quantisation."""
    rng = np.random.default_rng(seed)
    return np.round((theta + rng.normal(0.0, NOISE, theta.shape)) / QUANTUM) * QUANTUM


def torb_record(plant, max_velocity, max_acceleration, distance, free=10.0, seed=0):
    """Return the record of a TORB move followed by ``free`` seconds of free response."""
    move = TorbPlanner('torb', max_velocity, max_acceleration).plan(0.0, distance)
    t = np.arange(0.0, move.duration + free, 1.0 / RATE)
    position, _, acceleration = move.sample(t)
    _, _, theta, _ = split_state(plant, simulate(plant, t, acceleration))
    return Record(t, position, sensed(theta, seed)), move.duration


def write_csv(record: Record) -> str:
    n = record.channels
    header = 't,trolley,' + ','.join(f'theta_{i}' for i in range(1, n + 1))
    stream = io.StringIO()
    np.savetxt(stream, np.column_stack([record.t, record.trolley, record.theta]),
               fmt='%.10g', delimiter=',', header=header, comments='')
    return stream.getvalue()


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope='module')
def quintuple():
    """Return a small TORB move of 5 cm at 0.5 m/s^2 (swing up to 4 deg), 10 s after it."""
    return torb_record(QUINTUPLE, 0.03, 0.5, 0.05)


@pytest.fixture(scope='module')
def weak_mode():
    """Return a TORB whose ramps last one period of mode 5: that mode stays near rest."""
    omega5 = linear_modes(QUINTUPLE).omega[4]
    acceleration = 0.05
    return torb_record(QUINTUPLE, acceleration * 2 * np.pi / omega5, acceleration, 0.02,
                       seed=1)


@pytest.mark.slow
def test_quintuple_rig_from_a_torb_move(quintuple):
    """All five modes within 0.1 % and 0.002, confident, window after the move."""
    record, move_time = quintuple
    result = identify(record)
    truth = linear_modes(QUINTUPLE)
    assert len(result.modes) == 5 and not any(m.uncertain for m in result.modes)
    omega = np.array([m.omega for m in result.modes])
    zeta = np.array([m.zeta for m in result.modes])
    np.testing.assert_allclose(omega, truth.omega, rtol=FREQUENCY_TOLERANCE)
    np.testing.assert_allclose(zeta, truth.zeta, atol=DAMPING_TOLERANCE)
    # The detected window starts after the move, within the smoothing span.
    assert move_time <= result.window[0] <= move_time + 0.06
    assert sum(m.share for m in result.modes) == pytest.approx(1.0, abs=1e-9)
    # Uncertainties are small but not zero, and the suggested tolerances cover them.
    for m in result.modes:
        assert 0.0 < m.omega_sigma < FREQUENCY_TOLERANCE * m.omega
        assert 0.0 < m.zeta_sigma < DAMPING_TOLERANCE
    assert result.frequency_tolerance >= 3 * max(m.omega_sigma / m.omega for m in result.modes)


@pytest.mark.slow
def test_requested_number_of_modes_agrees(quintuple):
    record, _ = quintuple
    result = identify(record, modes=5)
    np.testing.assert_allclose([m.omega for m in result.modes], linear_modes(QUINTUPLE).omega,
                               rtol=FREQUENCY_TOLERANCE)


@pytest.mark.slow
def test_barely_excited_mode_is_not_invented(weak_mode):
    """Mode 5 left near rest: absent from the automatic result, flagged when asked for."""
    record, _ = weak_mode
    truth = linear_modes(QUINTUPLE)
    automatic = identify(record)
    confident = [m.omega for m in automatic.confident]
    np.testing.assert_allclose(confident, truth.omega[:4], rtol=FREQUENCY_TOLERANCE)
    forced = identify(record, modes=5)
    assert [m.uncertain for m in forced.modes].count(True) == 1
    np.testing.assert_allclose([m.omega for m in forced.confident], truth.omega[:4],
                               rtol=FREQUENCY_TOLERANCE)
    weak = next(m for m in forced.modes if m.uncertain)
    assert weak.omega_sigma > 10 * max(m.omega_sigma for m in forced.confident)


@pytest.mark.slow
def test_cli_json_yaml_and_plot(capsys, tmp_path, quintuple):
    record, _ = quintuple
    path = tmp_path / 'record.csv'
    path.write_text(write_csv(record))
    params = tmp_path / 'modes.yaml'
    figure = tmp_path / 'modes.png'
    code, out, err = run(capsys, '--csv', str(path), '--json', '--yaml', str(params),
                         '--plot', str(figure))
    assert code == 0 and err == ''
    summary = json.loads(out)
    omega = [m['natural_frequency'] for m in summary['modes']]
    np.testing.assert_allclose(omega, linear_modes(QUINTUPLE).omega, rtol=FREQUENCY_TOLERANCE)
    assert summary['frequency_tolerance'] > 0 and summary['damping_tolerance'] > 0
    # The params file works for the shaper as it stands, merged with the rig's limits.
    values = load_params_file(str(params), 'shaper')
    values.update(max_acceleration=0.9, max_velocity=0.3)
    cfg = ShaperConfig.from_values(values)
    np.testing.assert_allclose(cfg.natural_frequencies, omega, rtol=1e-6)
    assert figure.stat().st_size > 10_000
    code, out, err = run(capsys, '--csv', str(path))
    assert code == 0 and 'suggested frequency_tolerance' in out and len(
        out.splitlines()) == 5 + 3


def test_non_uniform_time_stamps(quintuple):
    """Jittered stamps (a recorded topic) are resampled onto a uniform grid first."""
    record, _ = quintuple
    rng = np.random.default_rng(5)
    keep = np.sort(rng.choice(record.t.size, record.t.size * 9 // 10, replace=False))
    jittered = Record(record.t[keep], record.trolley[keep], record.theta[keep])
    result = identify(jittered, window=(2.0,))
    np.testing.assert_allclose([m.omega for m in result.confident],
                               linear_modes(QUINTUPLE).omega, rtol=FREQUENCY_TOLERANCE)


def creeping_pendulum(start, seed=2):
    """Return a single pendulum on a soft drive: the trolley lags its setpoint by seconds.

    The drive is a critically damped lag of 1.5 s behind a TORB setpoint of 0.2 m, so the
    trolley creeps towards the goal long after the setpoint stopped; the record starts at
    ``start`` [s] after the setpoint began.
    """
    plant = Pendulum((1.0,), (1.0,), joint_damping=(0.02,))
    move = TorbPlanner('torb', 0.2, 0.5).plan(0.0, 0.2)
    t = np.arange(0.0, 25.0, 1.0 / RATE)
    setpoint, _, _ = move.sample(t)
    tau = 1.5
    lag = scipy.signal.lti([1.0], [tau ** 2, 2 * tau, 1.0])
    _, position, _ = scipy.signal.lsim(lag, setpoint, t)
    acceleration = np.gradient(np.gradient(position, t), t)
    _, _, theta, _ = split_state(plant, simulate(plant, t, acceleration))
    inside = t >= start
    record = Record(t[inside], position[inside], sensed(theta[inside], seed))
    return record, linear_modes(plant)


@pytest.mark.parametrize('start', [0.0, 9.3])
def test_soft_drive_creep_and_records_that_start_mid_response(start):
    """Find the swing mode within 0.2 % while the trolley still creeps.

    From the whole record, or from one that starts in the middle of the free response.
    """
    record, truth = creeping_pendulum(start)
    result = identify(record)
    assert len(result.confident) == 1
    mode = result.confident[0]
    assert mode.omega == pytest.approx(truth.omega[0], rel=2e-3)
    assert mode.zeta == pytest.approx(truth.zeta[0], abs=DAMPING_TOLERANCE)


@pytest.mark.slow
@settings(max_examples=12, deadline=None, derandomize=True)
@given(st.integers(1, 3), st.randoms(use_true_random=False))
def test_random_modes_of_synthetic_free_responses(count, random):
    """Find 1 to 3 random modes: frequency within 0.1 %, damping within 0.002.

    Modes at 1.5..40 rad/s, 5 % apart, zeta 0..0.05, in three channels of 8 s at 200 Hz
    with 0.01 deg noise and 0.001 deg quantisation.
    """
    rng = np.random.default_rng(random.getrandbits(32))
    while True:
        omega = np.sort(rng.uniform(1.5, 40.0, count))
        if count == 1 or np.all(np.diff(omega) > 0.05 * omega[1:]):
            break
    zeta = rng.uniform(0.0, 0.05, count)
    t = np.arange(0.0, 8.0, 1.0 / 200.0)
    amplitude = rng.uniform(0.2, 1.0, (count, 3)) * np.radians(1.0)
    phase = rng.uniform(0.0, 2 * np.pi, (count, 3))
    theta = sum(amplitude[k] * np.exp(-zeta[k] * omega[k] * t[:, None])
                * np.cos(omega[k] * np.sqrt(1 - zeta[k] ** 2) * t[:, None] + phase[k])
                for k in range(count))
    result = identify(Record(t, np.zeros_like(t), sensed(theta, 0)))
    assert len(result.confident) == count
    np.testing.assert_allclose([m.omega for m in result.confident], omega, rtol=1e-3)
    np.testing.assert_allclose([m.zeta for m in result.confident], zeta, atol=2e-3)


def _bad(rows, header='t,trolley,theta_1,theta_2'):
    return header + '\n' + '\n'.join(','.join(f'{v:g}' if isinstance(v, float) else str(v)
                                             for v in row) for row in rows) + '\n'


def _good_rows(count=2000):
    t = np.arange(count) / 200.0
    return [[ti, 0.0, 0.01 * np.cos(3 * ti), 0.02 * np.cos(3 * ti)] for ti in t]


def _with(rows, row, column, value):
    rows = [list(r) for r in rows]
    rows[row][column] = value
    return rows


@pytest.mark.parametrize('text, reason', [
    (_bad(_good_rows(20)), 'record too short: 20 samples'),
    (_bad(_with(_good_rows(), 100, 2, 'nan')), 'theta is NaN or infinite at sample 100'),
    (_bad(_with(_good_rows(), 50, 0, 0.1)), 'time must increase strictly'),
    (_bad([[i / 200.0, 0.0, 0.0, 0.0] for i in range(2000)]), 'constant in the window'),
    (_bad([r[:3] for r in _good_rows()]), 'line 2 has 3 values'),
    (_bad(_good_rows(), header='time,x,theta_1,theta_2'), 'expected the header'),
    (_bad(_good_rows(), header='t,trolley'), 'expected the header'),
    (_bad(_with(_good_rows(), 7, 3, 'abc')), 'line 9 holds a value that is not a number'),
    ('', 'empty CSV'),
])
def test_bad_records_give_one_error_line(capsys, tmp_path, text, reason):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    code, out, err = run(capsys, '--csv', str(path))
    assert code == 2 and out == ''
    assert len(err.splitlines()) == 1 and err.startswith('identify: error: ')
    assert reason in err


@pytest.mark.parametrize('argv, reason', [
    (['--modes', '0'], '--modes'),
    (['--window', '5', '1'], '--window'),
    (['--window', '1', '2', '3'], '--window'),
    (['--modes', 'x'], 'invalid int value'),
    (['--csv', 'missing.csv'], 'cannot read missing.csv'),
    (['--window', '9.8'], 'record too short: the window'),
])
def test_bad_options_give_one_error_line(capsys, tmp_path, argv, reason):
    path = tmp_path / 'good.csv'
    path.write_text(_bad(_good_rows()))
    if '--csv' not in argv:
        argv = ['--csv', str(path), *argv]
    code, out, err = run(capsys, *argv)
    assert code == 2 and len(err.splitlines()) == 1 and reason in err


def test_read_csv_round_trip(quintuple):
    record, _ = quintuple
    back = read_csv(io.StringIO(write_csv(record)))
    np.testing.assert_allclose(back.theta, record.theta, rtol=1e-9, atol=1e-15)
    with pytest.raises(IdentifyError, match='record: expected t'):
        Record(np.arange(100.0), np.zeros(99), np.zeros((100, 2)))
