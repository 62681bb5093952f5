"""The ``demo`` executable: the comparison table and the plot, skipped methods, bad input."""

import os
import re
import subprocess

import installed
import pytest

from shaped_cmd_ros.cli import demo
from shaped_cmd_ros.design import DesignError
from shaped_cmd_ros.joystick import SCRIPT, TIMEOUT
from shaped_cmd_ros.stream import LIMIT_TOLERANCE

pytestmark = pytest.mark.ros  # the nodes, the middleware and the install

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
PNG = b'\x89PNG\r\n\x1a\n'


def row(out, method):
    """Return the numbers of a method's table row."""
    match = re.search(rf'^{method}\s+(.*)$', out, re.MULTILINE)
    assert match, out
    return match.group(1).split()


def test_installed_demo_prints_the_table_and_writes_the_plot(tmp_path):
    # A short move and window keep it quick; the default plot lands in the working directory.
    proc = subprocess.run(
        [installed.executable('demo'), '--goal', '0.2', '--methods', 'torb,pic',
         '--window', '1.0', '--ros-args', '--params-file', QUINTUPLE],
        env=installed.env(), cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert 'real time' in out and 'Traceback' not in proc.stderr
    # One table per plant input (--input both, the default): setpoint, then trajectory.
    first, second = out.split('input: trajectory')
    assert 'input: setpoint' in first
    for table in (first, second):
        torb, pic = row(table, 'torb'), row(table, 'pic')
        assert torb[1] == '1.000' and torb[-1] == '100.00'
        move_time, ratio, peak, swing, share = map(float, pic)
        assert ratio > 1.0 and peak <= 0.9 and share < 10.0 and swing < 0.1 * float(torb[3])
    plot = tmp_path / 'demo.png'
    assert f'plot: {plot}' in out
    assert plot.read_bytes()[:8] == PNG


def test_unavailable_method_is_skipped_with_a_note(capfd, tmp_path, monkeypatch):
    # capfd, not capsys: rclpy's events executor enables faulthandler on the real stderr.
    real = demo.make_planner

    def planner(cfg):
        if cfg.method == 'wic':
            raise DesignError("method 'wic' is not available yet")
        return real(cfg)

    monkeypatch.setattr(demo, 'make_planner', planner)
    plot = tmp_path / 'two.png'
    code = demo.main(['--goal', '0.1', '--methods', 'wic,pic', '--window', '0.5', '--plot',
                      str(plot), '--input', 'setpoint', '--ros-args', '--params-file',
                      QUINTUPLE])
    out = capfd.readouterr().out
    assert code == 0, out
    assert "note: wic: skipped: method 'wic' is not available yet" in out
    assert row(out, 'pic')[1] == '-'  # no TORB to compare with
    assert 'input:' not in out and '(trajectory)' not in out  # one input, one table
    assert not re.search(r'^wic\s', out, re.MULTILINE)
    assert plot.read_bytes()[:8] == PNG


#: Largest swing after any change of the joystick run, as a share of the unshaped ramp's
#: after the same change [%]: 0.06 to 0.32 % measured for the PIC (0.07 to 0.25 % for the
#: WIC) on the quintuple rig, under the load of the closed loop.
JOYSTICK_SHARE = 2.0


@pytest.mark.slow
def test_joystick_demo_swings_a_fraction_of_the_ramp_and_stops_at_the_limit(capfd, tmp_path):
    # capfd, not capsys: rclpy's events executor enables faulthandler on the real stderr.
    plot = tmp_path / 'joystick.png'
    code = demo.main(['--joystick', '--methods', 'pic', '--plot', str(plot), '--ros-args',
                      '--params-file', QUINTUPLE])
    out = capfd.readouterr().out
    assert code == 0, out
    assert 'position_limits [-0.5, 1.6] m for the run' in out
    header = next(line for line in out.splitlines() if line.startswith('change'))
    assert header.split() == ['change', 't', 'request', 'swing', 'latency', 'swing',
                              'latency', 'of', 'torb']
    labels = [r.label if r.velocity is not None else TIMEOUT for r in SCRIPT]
    for label in labels:
        numbers = row(out, label)[-5:]  # torb swing, latency; pic swing, latency, share
        torb, _, pic, _, share = map(float, numbers)
        assert torb > 1.0  # degrees: the ramp leaves the load swinging
        assert share == pytest.approx(100.0 * pic / torb, abs=0.01)
        assert share < JOYSTICK_SHARE, out
    for method in ('torb', 'pic'):
        final = re.search(rf'^final {method}: setpoint (\S+) m, trolley (\S+) m; furthest past '
                          r'the limit (\S+) m$', out, re.MULTILINE)
        assert final, out
        setpoint, trolley, past = map(float, final.groups())
        assert past <= LIMIT_TOLERANCE  # never past the limit, setpoints nor trolley
        # At rest at the limit (the last request drove into it), to the sampling bound.
        assert setpoint == pytest.approx(1.6, abs=1e-6) and trolley == pytest.approx(1.6,
                                                                                     abs=1e-6)
    assert plot.read_bytes()[:8] == PNG


@pytest.mark.parametrize('args, ros, words', [
    (['--methods', 'pic,fast'], [], "'--methods'"),
    (['--goal', 'nan'], [], "'--goal'"),
    (['--window', '0'], [], "'--window'"),
    ([], ['-p', 'max_velocity:=-1.0'], "'max_velocity'"),
    ([], ['--params-file', '/nonexistent.yaml'], 'cannot read'),
    (['--joystick', '--limits', '0.5', '2.0'], [], "'--limits'"),
    (['--joystick', '--workflow'], [], "'--joystick'"),
    (['--joystick'], ['-p', 'velocity_timeout:=0.0'], "'velocity_timeout'"),
])
def test_bad_input_is_one_error_line(capsys, args, ros, words):
    code = demo.main(args + ['--ros-args', '--params-file', QUINTUPLE] + ros)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith('demo: error:') and words in err
