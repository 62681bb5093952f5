"""The identification workflow offline: the plant model of config/servo_pendulum.yaml.

The same steps as the demo's closed loop (:func:`shaped_cmd_ros.workflow.run_workflow`),
each move simulated by :func:`~shaped_cmd_ros.runs.simulate_run` (the exact planned move
at 1 kHz, deterministic): a 0.2 m TORB test move and 20 s of free response, identify,
then 1 m moves of every design. Measured (swing from the stop over the drive's settling
time, 1.66 s, plus 10.7 s; residual over the last 10.7 s):

=======================  =========  ===========  ===========  ==============
design                   tau [s]    move [s]     swing [deg]  residual [deg]
=======================  =========  ===========  ===========  ==============
pic, formula             4.906      9.812        0.0736       0.0736
pic, identified          5.016      10.032       0.0144       0.0001
pic +-5 %, identified    5.608      11.215       0.0256       0.0032
zv, formula              5.141      7.141        0.1915       0.1503
zvd, formula             8.616      10.616       0.0260       0.0070
=======================  =========  ===========  ===========  ==============
"""

import dataclasses

import numpy as np
import pytest

from shaped_cmd_ros import workflow as wf
from shaped_cmd_ros.config import PlantConfig, ShaperConfig, load_params_file
from shaped_cmd_ros.identify import IdentifyError
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.plant.drive import Plant, plant_from_config
from shaped_cmd_ros.plot import plot_workflow
from shaped_cmd_ros.runs import simulate_run

CONFIG = 'config/servo_pendulum.yaml'
SHAPER = ShaperConfig.from_values(load_params_file(CONFIG, 'shaper'), any_method=True)
PLANT = plant_from_config(PlantConfig.from_values(load_params_file(CONFIG, 'plant')))
PNG = b'\x89PNG\r\n\x1a\n'


def offline(plant):
    """Return the workflow's runner on the plant model."""
    def runner(shaper, planner, goal, window):
        return simulate_run(plant, shaper.method, planner, shaper.initial_position, goal,
                            window)
    return runner


@pytest.fixture(scope='module')
def servo():
    return wf.run_workflow(SHAPER, offline(PLANT), wf.settle_time(PLANT))


def results(workflow):
    return {r.candidate.key: r for r in workflow.results}


@pytest.mark.slow
def test_the_identified_mode_is_the_closed_loop_one(servo):
    """The test move's record gives the closed loop's swing mode, not the formula's."""
    modes = PLANT.modes()
    confident = servo.identification.confident
    assert len(confident) == 1
    assert confident[0].omega == pytest.approx(modes.omega[0], rel=2e-3)
    assert confident[0].zeta == pytest.approx(modes.zeta[0], abs=5e-4)
    # The formula is 2.8 % off: the workflow has something to correct.
    assert SHAPER.natural_frequencies[0] > 1.02 * confident[0].omega


def test_pic_from_the_identified_modes_beats_zvd_on_the_formula(servo):
    """Less swing after the stop than ZVD at the formula, in a shorter move.

    With the transient of the drive included (swing) and without it (residual); and
    the identified PIC cuts the formula PIC's residual vibration by over 10 times.
    """
    r = results(servo)
    pic, zvd, formula = r['pic_identified'], r['zvd_formula'], r['pic_formula']
    assert pic.run.move_time < zvd.run.move_time
    assert pic.run.swing < zvd.run.swing
    assert pic.residual < zvd.residual
    assert pic.residual < 0.1 * formula.residual
    # The band design at the identified modes leaves less than the formula's PIC and
    # ZV, and costs a longer command than the plain identified PIC.
    robust = r['pic_robust']
    assert robust.residual < formula.residual and robust.residual < r['zv_formula'].residual
    assert robust.command_length > pic.command_length


def test_every_design_is_run_and_reported(servo, tmp_path):
    keys = [r.candidate.key for r in servo.results]
    assert keys == ['pic_formula', 'pic_identified', 'pic_robust', 'zv_formula',
                    'zvd_formula']
    # Every compared move ends at the goal, at rest within the drive's creep.
    for r in servo.results:
        assert r.run.position[-1] == pytest.approx(SHAPER.initial_position + 1.0, abs=0.01)
        assert r.run.t[-1] >= r.run.move_time + servo.settle + servo.window
    text = wf.table(servo)
    assert all(r.candidate.label in text for r in servo.results)
    modes = wf.modes_text(servo, SHAPER, PLANT)
    assert 'formula' in modes and 'identified' in modes and 'linear closed loop' in modes
    path = tmp_path / 'workflow.png'
    plot_workflow(str(path), servo)
    assert path.read_bytes()[:8] == PNG


def test_settling_time_of_the_drives():
    """log(100) over the slowest real pole of the servo loop; none for the ideal drive."""
    modes = PLANT.modes()
    slowest = np.min(modes.omega[~modes.oscillatory])
    assert wf.settle_time(PLANT) == pytest.approx(np.log(100.0) / slowest, rel=1e-12)
    assert wf.settle_time(Plant(PLANT.pendulum)) == 0.0


def test_the_robust_band_is_never_narrower_than_the_identification(servo):
    wide = wf.candidates(SHAPER, servo.identification, band=0.1)
    robust = next(c for c in wide if c.key == 'pic_robust')
    assert robust.cfg.frequency_tolerance == 0.1
    assert robust.cfg.natural_frequencies == pytest.approx(
        [m.omega for m in servo.identification.confident])
    with pytest.raises(ValueError, match='band'):
        wf.candidates(SHAPER, servo.identification, band=0.0)


def test_no_confident_mode_is_one_clear_error(servo):
    nothing = dataclasses.replace(servo.identification, modes=tuple(
        dataclasses.replace(m, uncertain=True) for m in servo.identification.modes))
    with pytest.raises(IdentifyError, match='no mode identified with confidence'):
        wf.identified_config(SHAPER, nothing)


@pytest.mark.slow
def test_with_the_ideal_drive_the_workflow_confirms_the_formula():
    """Without the servo the identified swing is sqrt(g / l), and the designs agree.

    (The noise-free record also shows the nonlinear pendulum's third harmonic, 3 omega
    at a 0.6 deg swing, confidently: without sensor noise nothing hides it.)
    """
    plant = Plant(PLANT.pendulum)
    result = wf.run_workflow(SHAPER, offline(plant), wf.settle_time(plant),
                             keys=('pic_formula', 'pic_identified'))
    mode = result.identification.confident[0]
    assert mode.omega == pytest.approx(np.sqrt(9.81 / 12.0), rel=2e-3)
    assert abs(mode.zeta) < 5e-4
    formula, identified = (r.residual for r in result.results)
    # Both leave next to nothing: under 1 % of what the servo's formula PIC leaves.
    assert max(formula, identified) < 1e-2 * np.radians(0.0736)


@pytest.mark.slow
@pytest.mark.parametrize('config', ['config/quintuple_pendulum.yaml', CONFIG])
def test_what_the_robust_options_cost_in_command_length(config):
    """Every robust option lengthens the command; minimum_time shortens it.

    The ordering of the README's cost table: a wider band costs more than a narrower one.
    """
    base = ShaperConfig.from_values(load_params_file(config, 'shaper'))
    tau = {name: make_planner(dataclasses.replace(base, **options)).command_length
           for name, options in (('plain', {}), ('minimum_time', {'minimum_time': True}),
                                 ('5 %', {'frequency_tolerance': 0.05}),
                                 ('10 %', {'frequency_tolerance': 0.10}),
                                 ('derivative', {'derivative_modes': (1,)}))}
    assert tau['minimum_time'] < tau['plain'] < tau['5 %'] < tau['10 %']
    assert tau['derivative'] > tau['plain']
