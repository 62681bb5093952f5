"""The ``design`` executable: summary, JSON, CSV and errors, in-process and installed."""

import csv
import io
import json
import math
import os
import subprocess

import installed
import numpy as np
import pytest

from shaped_cmd_ros.cli import design, tool

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')


def run(capsys, *argv):
    code = design.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_json_summary(capsys, method):
    code, out, err = run(capsys, '--json', '--goal', '0.55', '--ros-args', '--params-file',
                         QUINTUPLE, '-p', f'method:={method}')
    assert code == 0 and err == ''
    s = json.loads(out)
    for key in ('method', 'command_length', 'move_time', 'peak_acceleration', 'cruise_velocity'):
        assert key in s
    assert s['method'] == method and s['goal'] == pytest.approx(0.55, abs=1e-12)
    assert s['peak_acceleration'] <= 0.9 and s['cruise_velocity'] <= 0.3 * (1 + 1e-12)
    assert s['cruise_velocity'] == pytest.approx(0.3, rel=1e-9) == s['design_cruise_velocity']
    assert s['move_time'] == pytest.approx(2 * s['command_length'] + (0.55 - 0.3 * s[
        'command_length']) / 0.3, rel=1e-9)


def test_json_cruise_of_a_short_move(capsys):
    """A move too short to reach max_velocity cruises at distance / tau, and says so."""
    code, out, _ = run(capsys, '--json', '--goal', '0.1', '--ros-args', '--params-file',
                       QUINTUPLE)
    s = json.loads(out)
    assert code == 0
    assert s['cruise_velocity'] == pytest.approx(0.1 / s['command_length'], rel=1e-12)
    assert s['design_cruise_velocity'] == pytest.approx(0.3, rel=1e-9)
    assert s['move_time'] == pytest.approx(2 * s['command_length'], rel=1e-12)


def test_csv_starts_and_ends_at_rest(capsys, tmp_path):
    path = tmp_path / 'move.csv'
    code, out, _ = run(capsys, '--csv', str(path), '--goal', '-0.4', '--ros-args',
                       '--params-file', QUINTUPLE)
    assert code == 0 and 'move time' in out
    rows = list(csv.reader(io.StringIO(path.read_text())))
    assert rows[0] == ['t', 'position', 'velocity', 'acceleration']
    data = np.array(rows[1:], dtype=float)
    assert data[0].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert data[-1, 1] == pytest.approx(-0.4, abs=1e-12) and data[-1, 2:].tolist() == [0.0, 0.0]
    np.testing.assert_allclose(np.diff(data[:, 0]), 1 / 500.0, rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize('method', ['pic', 'wic'])
def test_minimum_time_and_band_designs_through_the_parameters(capsys, method):
    """minimum_time is faster than the plain design; a frequency band costs length."""
    lengths = {}
    for name, extra in (('plain', []), ('fast', ['-p', 'minimum_time:=true']),
                        ('band', ['-p', 'frequency_tolerance:=0.1'])):
        code, out, _ = run(capsys, '--json', '--ros-args', '--params-file', QUINTUPLE,
                           '-p', f'method:={method}', *extra)
        assert code == 0
        lengths[name] = json.loads(out)['command_length']
    assert lengths['fast'] < 0.97 * lengths['plain'] < lengths['band']


@pytest.mark.slow
def test_damping_band_alone_through_the_parameters(capsys):
    """damping_tolerance with frequency_tolerance 0 asks for the band design too."""
    lengths = {}
    for name, extra in (('plain', []), ('damped', ['-p', 'damping_tolerance:=0.05'])):
        code, out, _ = run(capsys, '--json', '--ros-args', '--params-file', QUINTUPLE,
                           '-p', 'method:=wic', *extra)
        assert code == 0
        lengths[name] = json.loads(out)['command_length']
    # Measured: 1.0659 s against 1.1145 s: excess terms and 5 % instead of exact zeros.
    assert lengths['damped'] < lengths['plain']


def test_default_goal_is_one_metre_from_the_start(capsys):
    code, out, _ = run(capsys, '--json', '--ros-args', '--params-file', QUINTUPLE,
                       '-p', 'initial_position:=0.25')
    assert code == 0 and json.loads(out)['goal'] == pytest.approx(1.25, abs=1e-12)


@pytest.mark.parametrize('args, words', [
    (['-p', 'max_velocity:=-1.0'], "parameter 'max_velocity'"),
    (['-p', 'damping_ratios:=[1.0]'], "parameter 'damping_ratios'"),
    (['-p', 'max_acceleration:=.nan'], "parameter 'max_acceleration': must be finite"),
    (['-p', 'natural_frequencies:=[]'], "parameter 'natural_frequencies'"),
    (['-p', 'max_velocity:=fast'], "parameter 'max_velocity': expected a number"),
    (['-p', 'command_length:=0.5'], 'shortest admissible command_length is 1.093'),
    (['-p', 'position_limits:=[-1.0, 0.5]'], "parameter '--goal'"),
])
def test_bad_parameters_give_one_line_and_exit_2(capsys, args, words):
    code, out, err = run(capsys, '--ros-args', '--params-file', QUINTUPLE, *args)
    assert code == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('design: error: ') and words in err


@pytest.mark.ros
def test_installed_executable(tmp_path):
    """The colcon-installed script runs as ros2 run would run it."""
    exe, env = installed.executable('design'), installed.env()
    bad = subprocess.run([exe, '--ros-args', '-p', 'max_velocity:=1.0'], env=env,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and 'Traceback' not in bad.stderr
    assert "parameter 'natural_frequencies': is required" in bad.stderr
    good = subprocess.run([exe, '--json', '--ros-args', '--params-file', QUINTUPLE],
                          env=env, capture_output=True, text=True, timeout=60)
    assert good.returncode == 0, good.stderr
    assert json.loads(good.stdout)['command_length'] == pytest.approx(1.0931, abs=1e-4)


def test_numbers_are_read_as_rcl_reads_them(capsys):
    """1e-6 is a double for rcl (YAML 1.1 would read a string): a design error, no type's."""
    code, out, _ = run(capsys, '--json', '--ros-args', '--params-file', QUINTUPLE,
                       '-p', 'max_velocity:=3e-1')
    assert code == 0 and json.loads(out)['cruise_velocity'] == pytest.approx(0.3, rel=1e-12)
    code, _, err = run(capsys, '--ros-args', '--params-file', QUINTUPLE,
                       '-p', 'command_length:=1e-6')
    assert code == 2 and 'command_length 1e-06 s' in err and 'number' not in err


@pytest.mark.ros
def test_the_installed_executable_runs_without_the_setup_script():
    """Without ``source install/setup.bash`` (no PYTHONPATH, no AMENT_PREFIX_PATH)."""
    env = {'PATH': os.environ['PATH'], 'HOME': os.environ.get('HOME', '/')}
    proc = subprocess.run([installed.executable('design'), '--json', '--ros-args',
                           '--params-file', QUINTUPLE], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)['command_length'] == pytest.approx(1.0931, abs=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize('option, name', [('--csv', 'x.csv'), ('--plot', 'x.png')])
def test_an_unwritable_output_is_one_error_line(capsys, option, name):
    path = f'/nonexistent/dir/{name}'
    code, _, err = run(capsys, option, path, '--ros-args', '--params-file', QUINTUPLE)
    assert code == 2
    assert err == f'design: error: cannot write {path}: No such file or directory\n'


@pytest.mark.ros
def test_a_closed_pipe_ends_design_quietly():
    """``design --csv - | head -3``: no traceback, no message, the exit code of SIGPIPE."""
    proc = subprocess.Popen([installed.executable('design'), '--csv', '-', '--ros-args',
                             '--params-file', QUINTUPLE], env=installed.env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    head = [proc.stdout.readline() for _ in range(3)]
    proc.stdout.close()  # as head does after its lines
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert head[0] == 't,position,velocity,acceleration\n' and len(head[2].split(',')) == 4
    assert proc.returncode == tool.BROKEN_PIPE == 141 and err == '', err


def test_refused_goals_print_every_digit(capsys):
    code, _, err = run(capsys, '--goal', '5.0000001', '--ros-args', '--params-file',
                       QUINTUPLE, '-p', 'position_limits:=[-5.0, 5.0]')
    assert code == 2 and '5.0000001 m is outside position_limits [-5.0, 5.0]' in err


# -- the two-axis form: design --goal-xy X Y (node shaper_xy) ---------------------------

GANTRY = os.path.join(installed.CONFIG, 'xy_gantry.yaml')


def run_xy(capsys, *argv, goal=('1.0', '0.6')):
    return run(capsys, '--goal-xy', *goal, *argv, '--ros-args', '--params-file', GANTRY)


def test_xy_summary(capsys):
    code, out, err = run_xy(capsys)
    assert code == 0 and err == ''
    assert 'method            pic (straight)' in out
    assert 'move              (0, 0) m -> (1, 0.6) m (1.16619 m)' in out
    assert 'line deviation' in out
    rows = {line.split()[0]: line.split() for line in out.splitlines()
            if line.split()[0] in ('x', 'y')}
    assert rows['x'][2:5] == ['0.8999', '/', '0.9'] and rows['x'][5:8] == ['0.3000', '/', '0.3']
    assert rows['y'][5:8] == ['0.1800', '/', '0.25']  # 0.6 of x's: a straight line


def test_xy_json(capsys):
    code, out, _ = run_xy(capsys, '--json', goal=('-0.4', '0.7'))
    s = json.loads(out)
    assert code == 0 and s['method'] == 'pic' and s['straight'] is True
    for key in ('command_length', 'move_time', 'line_deviation', 'line_deviation_bound'):
        assert isinstance(s[key], float)
    assert s['goal'] == [-0.4, 0.7] and s['distance'] == pytest.approx(math.hypot(0.4, 0.7))
    assert s['line_deviation'] <= 1e-12 * s['distance'] and s['line_deviation_bound'] <= 1e-9
    x, y = s['x'], s['y']
    assert x['move_time'] == y['move_time'] == s['move_time']
    for a, limit_v in ((x, 0.3), (y, 0.25)):
        assert a['max_velocity'] == limit_v and a['max_acceleration'] == 0.9
        assert a['peak_velocity'] <= limit_v * (1 + 1e-12)
        assert a['peak_acceleration'] <= 0.9 * (1 + 1e-12)
        assert a['residual_percent'] <= 1e-3  # 5.7e-5 % measured
    # Velocities in proportion to the distances; y (0.7 m at 0.25 m/s) is the limit.
    assert y['cruise_velocity'] == pytest.approx(0.25, rel=1e-9)
    assert x['cruise_velocity'] == pytest.approx(0.25 * 0.4 / 0.7, rel=1e-9)


def test_xy_moves_from_the_initial_position(capsys):
    code, out, _ = run(capsys, '--goal-xy', '1.0', '0.6', '--json', '--ros-args',
                       '--params-file', GANTRY, '-p', 'initial_position:=[0.5, -0.2]')
    s = json.loads(out)
    assert code == 0 and s['start'] == [0.5, -0.2] and s['goal'] == [1.0, 0.6]
    assert s['x']['distance'] == 0.5 and s['y']['distance'] == pytest.approx(0.8)


def test_xy_json_with_different_modes_moves_in_step(capsys):
    code, out, _ = run(capsys, '--goal-xy', '1.0', '0.6', '--json', '--ros-args',
                       '--params-file', GANTRY, '-p', 'natural_frequencies_y:=[3.0]')
    s = json.loads(out)
    assert code == 0 and s['straight'] is False and s['path'] == 'in step'
    assert s['x']['move_time'] == pytest.approx(s['y']['move_time'], abs=1e-12)
    assert s['line_deviation'] > 1e-3  # the axes' shapes differ: the path bends


def test_xy_csv_rows_start_and_end_at_rest(capsys, tmp_path):
    path = tmp_path / 'xy.csv'
    code, out, _ = run_xy(capsys, '--csv', str(path), goal=('0.5', '-0.3'))
    assert code == 0 and 'move time' in out
    rows = list(csv.reader(io.StringIO(path.read_text())))
    assert rows[0] == ['t', 'x', 'y', 'vx', 'vy', 'ax', 'ay']
    data = np.array(rows[1:], dtype=float)
    assert data[0].tolist() == [0.0] * 7
    assert data[-1, 1:3].tolist() == [0.5, -0.3] and data[-1, 3:].tolist() == [0.0] * 4
    np.testing.assert_allclose(np.diff(data[:, 0]), 1 / 500.0, rtol=1e-9)
    # Every row on the line from (0, 0) to (0.5, -0.3): y / x = -0.6.
    np.testing.assert_allclose(data[:, 2], -0.6 * data[:, 1], rtol=0, atol=1e-15)


def test_xy_csv_to_stdout(capsys):
    code, out, _ = run_xy(capsys, '--csv', '-')
    lines = out.splitlines()
    assert code == 0 and lines[0] == 't,x,y,vx,vy,ax,ay' and len(lines[1].split(',')) == 7


def test_xy_plot_is_written(capsys, tmp_path):
    path = tmp_path / 'top.png'
    code, _, _ = run_xy(capsys, '--plot', str(path))
    assert code == 0 and path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # One mode on y, five on x: in step, a swing panel of 5 and 1 columns.
    path.unlink()
    code, out, err = run(capsys, '--goal-xy', '1.0', '0.6', '--plot', str(path), '--ros-args',
                         '--params-file', GANTRY, '-p', 'natural_frequencies_y:=[3.0]')
    assert code == 0, err
    assert 'in step' in out and path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


@pytest.mark.slow
def test_xy_compare(capsys, tmp_path):
    path = tmp_path / 'compare.png'
    code, out, _ = run_xy(capsys, '--compare', '--plot', str(path))
    assert code == 0 and path.read_bytes()[:4] == b'\x89PNG'
    lines = {line.split()[0]: line.split() for line in out.splitlines()[2:]}
    assert set(lines) == set(design.METHODS)
    assert lines['pic'][1] == 'straight' and lines['torb'][1:3] == ['per', 'axis']
    code, out, _ = run_xy(capsys, '--compare', '--json')
    rows = {r['method']: r for r in json.loads(out)}
    assert rows['torb']['ratio_to_torb'] == 1.0
    for method in ('pic', 'wic'):
        assert rows[method]['straight'] and rows[method]['line_deviation'] <= 1e-15
    for method in ('torb', 'zv', 'zvd', 'ei', 'ruckig'):
        # Each axis alone: the shorter y move ends first, the path bends by 0.1 m and more.
        assert not rows[method]['straight'] and rows[method]['line_deviation'] > 0.1
        assert rows[method]['x']['move_time'] > rows[method]['y']['move_time']
    assert rows['torb']['x']['residual_percent'] > 100.0  # unshaped: 180 % measured


@pytest.mark.parametrize('argv, ros, words', [
    (['--goal-xy', 'nan', '0.5'], [], "parameter '--goal-xy': must be two finite numbers"),
    (['--goal-xy', '1.0', 'inf'], [], "parameter '--goal-xy': must be two finite numbers"),
    (['--goal-xy', '1.0', '0.5'], ['-p', 'position_limits:=[-1.0, 0.5, -1.0, 1.0]'],
     'x = 1.0 m is outside position_limits [-1.0, 0.5] of axis x'),
    (['--goal-xy', '0.0', '-1.5'], ['-p', 'position_limits:=[-1.0, 0.5, -1.0, 1.0]'],
     'y = -1.5 m is outside position_limits [-1.0, 1.0] of axis y'),
    (['--goal-xy', '1.0', '0.5', '--goal', '1.0'], [], "parameter '--goal': is the one-axis"),
    (['--goal-xy', '1.0', '0.5', '--compare', '--csv', 'x.csv'], [], "parameter '--csv'"),
    (['--goal-xy', '1.0', '0.5'], ['-p', 'max_velocity:=[0.3, 0.2, 0.1]'],
     "parameter 'max_velocity': expected [x, y] or one value for both"),
    (['--goal-xy', '1.0', '0.5'], ['-p', 'natural_frequencies_y:=[-1.0]'],
     "parameter 'natural_frequencies_y': must be > 0 rad/s"),
    (['--goal-xy', '1.0', '0.5'], ['-p', 'max_acceleration:=[0.9, 0.0]'],
     "parameter 'max_acceleration'"),
])
def test_xy_bad_input_gives_one_line_and_exit_2(capsys, argv, ros, words):
    code, out, err = run(capsys, *argv, '--ros-args', '--params-file', GANTRY, *ros)
    assert code == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('design: error: ') and words in err


@pytest.mark.parametrize('argv, words', [
    # A one-axis file has no shaper_xy section, a two-axis one no shaper section.
    (['--goal-xy', '1.0', '0.5', '--ros-args', '--params-file', QUINTUPLE],
     'no section for /shaper_xy'),
    (['--goal', '1.0', '--ros-args', '--params-file', GANTRY], 'no section for /shaper '),
    (['--goal-xy', '1.0', '0.5', '--ros-args', '-p', 'max_velocity:=0.3'],
     "parameter 'natural_frequencies': is required (no default): design --goal-xy reads "
     'the parameters of the node shaper_xy'),
])
def test_xy_parameters_of_the_wrong_node_are_refused(capsys, argv, words):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ''
    assert err.count('\n') == 1 and words in err


@pytest.mark.ros
def test_installed_executable_two_axes():
    proc = subprocess.run([installed.executable('design'), '--goal-xy', '1.0', '0.6', '--json',
                           '--ros-args', '--params-file', GANTRY], env=installed.env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s['straight'] and s['command_length'] == pytest.approx(1.0931, abs=1e-4)
