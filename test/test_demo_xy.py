"""``demo --goal-xy``: the two-axis closed loop against per-axis TORB, and its refusals."""

import os
import re

import installed
import pytest
import yaml

from shaped_cmd_ros.cli import demo

pytestmark = pytest.mark.ros  # the nodes and the middleware

GANTRY = os.path.join(installed.CONFIG, 'xy_gantry.yaml')
QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
PNG = b'\x89PNG\r\n\x1a\n'
#: The straight-line PIC's trolley off the line, closed loop and offline [m]: the plant
#: follows setpoints (or trajectory points) that are one profile times the line's
#: direction, so only rounding leaves it (1.4e-16 m measured).
LINE = 1e-12
#: PIC's load off the line and swing after the stop in each plane, as a share of per-axis
#: TORB's [%]. Measured on goal (0.4, 0.3), window 1 s: load 0.02 %, swing 0.04 to 0.5 %
#: (x) and 0.04 to 0.3 % (y) over runs and both inputs, the spread from the stalls of a
#: loaded machine.
SHARE = 5.0
#: Closed loop against the offline twin, for TORB's load deviation and swing [relative]:
#: 2 % and 1 % measured (setpoints at 500 Hz, extrapolated, against the exact move at 1 kHz).
TWIN = 0.1


def rows(text):
    """Return {method: the numbers of its row after the path} of the table in ``text``."""
    found = {}
    for method, path, numbers in re.findall(r'^(\w+)\s+(straight|per axis|in step)\s+(.*)$',
                                            text, re.MULTILINE):
        found[method] = (path, [float(x) for x in numbers.split()])
    return found


@pytest.mark.slow
def test_pic_keeps_the_line_and_swings_a_fraction_of_per_axis_torb(capfd, tmp_path):
    # capfd, not capsys: rclpy's events executor enables faulthandler on the real stderr.
    plot = tmp_path / 'top.png'
    code = demo.main(['--goal-xy', '0.4', '0.3', '--window', '1.0', '--plot', str(plot),
                      '--ros-args', '--params-file', GANTRY])
    out = capfd.readouterr().out
    assert code == 0, out
    assert 'move (0, 0) m -> (0.4, 0.3) m (0.5 m)' in out
    # One closed-loop table per plant input (--input both, the default), then the twin's.
    closed, offline = out.split('offline twin')
    _, setpoint, trajectory = closed.split('closed loop, input: ')
    assert setpoint.startswith('setpoint') and trajectory.startswith('trajectory')
    tables = rows(setpoint), rows(trajectory), rows(offline)
    for table in tables:
        assert list(table) == ['torb', 'pic'], out
        (torb_path, torb), (pic_path, pic) = table['torb'], table['pic']
        assert (torb_path, pic_path) == ('per axis', 'straight')
        # move time, / TORB, trolley off [m], load off [mm], %, swing x [deg], %, y, %
        assert torb[1] == 1.0 and torb[4] == torb[6] == torb[8] == 100.0
        assert torb[2] > 0.01 and torb[3] > 10.0  # per axis: the axes end apart, off the line
        assert min(torb[5], torb[7]) > 5.0  # degrees: TORB leaves the load swinging
        assert pic[1] > 1.0 and pic[2] < LINE
        for share, value, reference in ((pic[4], pic[3], torb[3]), (pic[6], pic[5], torb[5]),
                                        (pic[8], pic[7], torb[7])):
            assert share == pytest.approx(100.0 * value / reference, abs=0.02, rel=0.01)
            assert share < SHARE, out
    # The same planned moves: closed loop and offline agree on TORB's figures.
    _, torb_twin = tables[-1]['torb']
    for table in tables[:-1]:
        _, torb_closed = table['torb']
        assert torb_closed[0] == torb_twin[0]
        for k in (3, 5, 7):
            assert torb_closed[k] == pytest.approx(torb_twin[k], rel=TWIN)
    assert f'plot: {plot}' in out
    assert plot.read_bytes()[:8] == PNG


def _gantry_with(tmp_path, shaper=None, plant=None, drop=()):
    """Write the gantry's params file with changes to its sections; return its path."""
    with open(GANTRY, encoding='utf-8') as f:
        sections = yaml.safe_load(f)
    for key, changes in (('/**/shaper_xy', shaper), ('/**/plant', plant)):
        sections[key]['ros__parameters'].update(changes or {})
    for key in drop:
        del sections[key]
    path = tmp_path / 'gantry.yaml'
    path.write_text(yaml.safe_dump(sections))
    return str(path)


@pytest.mark.parametrize('args, file, words', [
    (['--goal-xy', 'nan', '0.3'], {}, "'--goal-xy': must be two finite numbers"),
    (['--goal-xy', '0.4', '2.0'], {'shaper': {'position_limits': [-1.0, 1.0, -1.0, 1.0]}},
     "'--goal-xy': y = 2.0 m is outside position_limits"),
    (['--goal-xy', '0.0', '0.0'], {}, 'where the move starts'),
    (['--goal-xy', '0.4', '0.3', '--goal', '1.0'], {}, "'--goal': is the one-axis goal"),
    (['--goal-xy', '0.4', '0.3', '--joystick'], {}, 'leave out --joystick'),
    (['--goal-xy', '0.4', '0.3', '--workflow'], {}, 'leave out --workflow'),
    (['--goal-xy', '0.4', '0.3', '--window', '-1'], {}, "'--window'"),
    (['--goal-xy', '0.4', '0.3'], {'drop': ['/**/shaper_xy']}, 'no section for /shaper_xy'),
    (['--goal-xy', '0.4', '0.3'], {'drop': ['/**/plant']}, 'no section for /plant'),
    (['--goal-xy', '0.4', '0.3'], {'plant': {'axes': 1, 'initial_position_y': 0.0}},
     "'axes': the plant has axes 1: demo --goal-xy needs a plant of axes 2"),
    (['--goal-xy', '0.4', '0.3'], {'plant': {'initial_position_y': 0.1}},
     "'initial_position': the plant starts at [0.0, 0.1] m"),
])
def test_bad_two_axis_input_is_one_error_line(capsys, tmp_path, args, file, words):
    code = demo.main(args + ['--ros-args', '--params-file', _gantry_with(tmp_path, **file)])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith('demo: error:') and words in err


def test_a_one_axis_params_file_names_the_missing_section(capsys):
    code = demo.main(['--goal-xy', '0.4', '0.3', '--ros-args', '--params-file', QUINTUPLE])
    err = capsys.readouterr().err
    assert code == 2 and 'no section for /shaper_xy' in err and len(err.splitlines()) == 1


def test_the_installed_demo_takes_goal_xy(tmp_path):
    """Where ``ros2 run`` finds it: the two-axis form is wired into the installed demo.

    A goal outside the shaper's position_limits is refused before any node starts: one
    error line naming the axis, exit code 2 (a closed-loop run is the slow test above).
    """
    import subprocess

    result = subprocess.run(
        [installed.executable('demo'), '--goal-xy', '0.4', '9.0', '--ros-args',
         '--params-file', GANTRY, '-p', 'position_limits:=[-1.0, 1.0, -1.0, 1.0]'],
        env=installed.env(), cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('demo: error:') and 'axis y' in lines[0]
