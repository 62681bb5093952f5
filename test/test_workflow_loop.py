"""``demo --workflow`` in the closed loop of the real nodes, on the servo-driven crane.

In-process through the demo's ``main``, with two of the five designs (the identified PIC
and ZVD at the pendulum formula) to keep it near a minute of real time: the TORB test
move recorded from joint_states, identify, then one 1 m move each. Measured in the full
demo (five designs, 138 s on the shared 2-core machine) against the offline twin of
test_workflow.py:

=======================  ==========  =================  ==================
design                   move [s]    swing [deg]        residual [deg]
                                     loop (offline)     loop (offline)
=======================  ==========  =================  ==================
pic, formula             9.812       0.0769 (0.0736)    0.0744 (0.0736)
pic, identified          10.032      0.0144 (0.0144)    0.0002 (0.0001)
pic +-5 %, identified    11.215      0.0256 (0.0256)    0.0032 (0.0032)
zv, formula              7.141       0.1913 (0.1915)    0.1502 (0.1503)
zvd, formula             10.616      0.0261 (0.0260)    0.0072 (0.0070)
=======================  ==========  =================  ==================
"""

import functools
import os
import re

import installed
import pytest

from shaped_cmd_ros import workflow
from shaped_cmd_ros.cli import demo, demo_workflow
from shaped_cmd_ros.config import PlantConfig, load_params_file
from shaped_cmd_ros.plant.drive import plant_from_config

SERVO = os.path.join(installed.CONFIG, 'servo_pendulum.yaml')
PNG = b'\x89PNG\r\n\x1a\n'


def row(out, label):
    """Return the numbers of a design's table row: tau, move time, swing, residual."""
    match = re.search(rf'^{re.escape(label)}\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)$', out,
                      re.MULTILINE)
    assert match, out
    return [float(x) for x in match.groups()]


@pytest.mark.ros
@pytest.mark.slow
def test_identified_pic_beats_zvd_on_the_formula_in_the_closed_loop(capfd, tmp_path,
                                                                     monkeypatch):
    """Less swing after the stop than ZVD at the pendulum formula, in a shorter move.

    And the identified mode is the closed loop's within 0.2 %.
    """
    monkeypatch.setattr(demo_workflow, 'run_workflow', functools.partial(
        workflow.run_workflow, keys=('pic_identified', 'zvd_formula')))
    plot = tmp_path / 'workflow.png'
    # capfd, not capsys: rclpy's events executor enables faulthandler on the real stderr.
    code = demo.main(['--workflow', '--record', '15', '--plot', str(plot), '--ros-args',
                      '--params-file', SERVO])
    out = capfd.readouterr().out
    assert code == 0, out
    plant = plant_from_config(PlantConfig.from_values(load_params_file(SERVO, 'plant')))
    identified = re.search(r'^identified\s+(\S+)\s+(\S+)\s+\+-', out, re.MULTILINE)
    assert float(identified.group(1)) == pytest.approx(plant.modes().omega[0], rel=2e-3)
    _, pic_time, pic_swing, pic_residual = row(out, 'pic, identified')
    _, zvd_time, zvd_swing, zvd_residual = row(out, 'zvd, formula')
    assert pic_time < zvd_time
    assert pic_swing < zvd_swing and pic_residual < zvd_residual
    assert plot.read_bytes()[:8] == PNG


@pytest.mark.parametrize('args, words', [
    (['--test-move', '0'], "'--test-move'"),
    (['--test-move', 'nan'], "'--test-move'"),
    (['--record', '-1'], "'--record'"),
    (['--band', '0'], "'--band'"),
    (['--band', '1.5'], "'--band'"),
])
def test_bad_workflow_options_are_one_error_line(capsys, args, words):
    code = demo.main(['--workflow', *args, '--ros-args', '--params-file', SERVO])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith('demo: error:') and words in err
