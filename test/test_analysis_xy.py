"""Two-axis analysis: the line deviation to its bound, the design modes' swing, the rig.

The comparison the issue asks for (a diagonal move of the quintuple rig, PIC straight
against per-axis TORB and ZV) is measured offline here, on the two planar pendulums.
"""

import math
import os
from functools import lru_cache

import installed
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_assist import peaks

from shaped_cmd_ros.analysis_xy import (
    across_line,
    design_swing,
    line_deviation,
    measure_xy,
    peak_acceleration,
    simulate_xy_run,
    swing_after_xy,
)
from shaped_cmd_ros.config import PlantConfig, XYShaperConfig, load_params_file
from shaped_cmd_ros.modes import Modes
from shaped_cmd_ros.move import Move, PolySegment
from shaped_cmd_ros.planners.xy import XYMove, build
from shaped_cmd_ros.plant.pendulum import Pendulum
from shaped_cmd_ros.residual import modal_response, modal_state

GANTRY = os.path.join(installed.CONFIG, 'xy_gantry.yaml')
QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
CFG = XYShaperConfig.from_values(load_params_file(GANTRY, 'shaper_xy'), any_method=True)
PLANT = PlantConfig.from_values(load_params_file(QUINTUPLE, 'plant'))
RIG = Pendulum(PLANT.masses, PLANT.lengths, PLANT.gravity)
START, DIAGONAL = (0.0, 0.0), (1.0, 0.6)
#: Swing window after the stop [s]: three periods of the rig's lowest mode (4.713 rad/s).
WINDOW = 4.0


@lru_cache(maxsize=None)
def planner(method):
    return build(*CFG.for_method(method).axes)


def test_across_line_known_points():
    start, goal = (1.0, 2.0), (4.0, 6.0)  # direction (0.6, 0.8)
    points = np.array([[1.0, 2.0], [7.0, 10.0], [5.0, -1.0], [-3.0, 5.0]])
    np.testing.assert_allclose(across_line(points, start, goal), [0.0, 0.0, 5.0, 5.0],
                               atol=1e-15)
    # No line: the distance from the start.
    np.testing.assert_allclose(across_line(points, start, start), [0.0, 10.0, 5.0, 5.0])


def exact_deviation(move):
    """Return the largest |d| of a move of constant accelerations on each piece, exactly.

    d(t) across the line is quadratic between the segment ends of both axes: its largest
    |d| on a piece is at an end or at the vertex, found from three samples of the piece
    (the quadratic through them is d itself).
    """
    start = np.array([move.x.position, move.y.position])
    goal = np.array([move.x.end_position, move.y.end_position])
    u = (goal - start) / math.hypot(*(goal - start))
    knots = np.unique(np.concatenate([move.x.starts, move.y.starts]))
    best = 0.0
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        t = np.array([a, 0.5 * (a + b), b])
        p = move.sample(t)[0] - start
        d = p[:, 0] * u[1] - p[:, 1] * u[0]
        h = b - a
        # The quadratic through (0, d0), (h / 2, dm), (h, d1): d0 + c1 s + c2 s^2.
        c1, c2 = (4 * d[1] - 3 * d[0] - d[2]) / h, 2 * (d[0] - 2 * d[1] + d[2]) / h ** 2
        values = [abs(d[0]), abs(d[2])]
        if c2 != 0.0 and 0.0 < -c1 / (2 * c2) < h:
            s = -c1 / (2 * c2)
            values.append(abs(d[0] + c1 * s + c2 * s * s))
        best = max(best, *values)
    return best


coordinate = st.floats(-2.0, 2.0)


@settings(max_examples=40, deadline=None)
@given(goal=st.tuples(coordinate, coordinate), tolerance=st.sampled_from([1e-9, 1e-6, 1e-4]))
def test_deviation_of_per_axis_torb_is_exact_to_its_bound(goal, tolerance):
    """Per-axis TORB: constant accelerations, so the exact deviation has a closed form."""
    if math.hypot(*goal) < 1e-3:
        return
    move = planner('torb').plan(START, goal)
    exact = exact_deviation(move)
    dev = line_deviation(move, tolerance)
    assert dev.bound <= tolerance * (1 + 1e-12)
    # The grid sees at most the true largest distance (rounding: 1e-15 m), at least that
    # less the bound.
    assert exact - dev.bound - 1e-15 <= dev.value <= exact + 1e-15
    assert across_line(move.sample(np.array([dev.time]))[0], START, goal)[0] == pytest.approx(
        dev.value, abs=1e-15)


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(start=st.tuples(coordinate, coordinate), goal=st.tuples(coordinate, coordinate))
def test_a_straight_pic_move_deviates_by_rounding_only(start, goal):
    """Straight PIC: <= 1e-12 of the distance, for distances of 1 mm and more (2 m range)."""
    distance = math.hypot(goal[0] - start[0], goal[1] - start[1])
    if distance < 1e-3:
        return
    move = planner('pic').plan(start, goal)
    assert line_deviation(move).value <= 1e-12 * distance


def test_a_move_back_to_its_start_has_no_line():
    there_and_back = Move.of(0.0, 0.0, [PolySegment(1.0, (1.0,)), PolySegment(2.0, (-1.0,)),
                                        PolySegment(1.0, (1.0,))], goal=0.0)
    with pytest.raises(ValueError, match='ends where it starts'):
        line_deviation(XYMove(there_and_back, Move.rest(0.0)))
    assert line_deviation(planner('pic').plan(START, START)).value == 0.0


def test_peak_acceleration_is_that_of_the_closed_forms():
    for method in ('pic', 'torb', 'zvd', 'ruckig'):
        move = planner(method).plan(START, DIAGONAL)
        for axis in (move.x, move.y):
            dense = np.max(np.abs(axis.sample(np.linspace(0.0, axis.duration, 200_001))[2]))
            exact = peak_acceleration(axis)
            assert exact == pytest.approx(peaks(axis)[1], rel=1e-12)
            assert dense <= exact * (1 + 1e-12) and dense >= exact * (1 - 1e-4)


@settings(max_examples=30, deadline=None)
@given(omega=st.floats(0.5, 40.0), zeta=st.floats(0.0, 0.5),
       f=st.floats(-2.0, 2.0).filter(lambda x: x == 0.0 or abs(x) > 1e-6))  # no subnormals
def test_modal_response_of_a_held_step_is_the_closed_form(omega, zeta, f):
    """A held constant input: q = f / omega^2 (1 - e^(-zeta omega t) (cos + zeta / r sin))."""
    dt, n = 2e-3, 1500
    modes = Modes([omega], zeta)
    q = modal_response(np.full(n, f), dt, modes)[:, 0]
    t = np.arange(n) * dt
    r = math.sqrt(1 - zeta ** 2)
    wd = omega * r
    closed = f / omega ** 2 * (1 - np.exp(-zeta * omega * t) * (np.cos(wd * t)
                                                                + zeta / r * np.sin(wd * t)))
    np.testing.assert_allclose(q, closed, rtol=0, atol=1e-10 * abs(f) / omega ** 2)
    # The residual evaluator's state after the first n - 1 samples is q's last value.
    z = modal_state(np.full(n - 1, f), dt, modes)[0]
    assert z.imag / wd == pytest.approx(q[-1], rel=0, abs=1e-11 * abs(f) / omega ** 2)


def test_the_design_swing_of_a_straight_move_stays_on_the_line():
    """Same modes, one shape: the equivalent bob moves along the line and stops with it."""
    move = planner('pic').plan(START, DIAGONAL)
    sw = design_swing(move, CFG.for_method('pic'))
    assert sw.t[-1] >= move.duration + 3 * 2 * math.pi / CFG.x.modes.omega[0]
    assert np.max(across_line(sw.load, START, DIAGONAL)) <= 1e-15  # 2.2e-16 m measured
    # The planes' offsets are in the proportion of the distances, mode by mode.
    np.testing.assert_allclose(0.6 * sw.offset_x, 1.0 * sw.offset_y, rtol=0, atol=1e-16)
    assert np.max(np.abs(sw.offset_x[:, 0])) > 0.02  # the mode does swing during the move
    after = sw.t > move.duration
    # After the stop: the residual, 5.7e-5 % of an unshaped step's U / omega (0.3 / 4.7 m).
    assert np.max(np.abs(sw.offset_x[after])) <= 1e-6 * 0.3 / CFG.x.modes.omega[0]


def test_swing_after_xy_takes_each_plane_in_the_window():
    t = np.linspace(0.0, 2.0, 201)
    phi = np.column_stack([np.where(t > 1.0, 0.1, 0.5), np.zeros_like(t)])
    psi = np.column_stack([np.zeros_like(t), np.where(t > 1.5, -0.3, 0.0)])
    assert swing_after_xy(t, phi, psi, 1.001, 0.5) == (0.1, 0.0)
    assert swing_after_xy(t, phi, psi, 1.001, 1.0) == (0.1, 0.3)


@lru_cache(maxsize=None)
def rig_run(method):
    return simulate_xy_run(RIG, planner(method), START, DIAGONAL, WINDOW)


@pytest.mark.slow
def test_diagonal_move_pic_straight_against_per_axis_torb_and_zv():
    """The issue's comparison on the quintuple rig, (0, 0) -> (1.0, 0.6) m, 1 kHz.

    Measured (swing: the largest |angle| of any cable in the 4 s after the stop):

    ======  ======  ==========  ==========  ================
    method  move    trolley     load        swing x / y
            [s]     off [m]     off [m]     [deg]
    ======  ======  ==========  ==========  ================
    pic     4.426   2.2e-16     1.23e-05    0.0122 / 0.0027
    torb    3.667   0.142       0.167       33.6 / 16.3
    zv      5.073   0.119       0.135       0.0049 / 0.0037
    ======  ======  ==========  ==========  ================
    """
    pic, torb, zv = rig_run('pic'), rig_run('torb'), rig_run('zv')
    assert pic.straight and not torb.straight
    assert pic.move_time == pytest.approx(4.4264, abs=1e-3)
    assert pic.trolley_deviation.value <= 1e-15
    assert torb.trolley_deviation.value > 0.1 and zv.trolley_deviation.value > 0.1
    # The load keeps to the line to 2e-4 of per-axis TORB's and ZV's distance from it
    # (7.4e-5 and 9.1e-5 measured): what is left is the planar models' nonlinear terms.
    for other in (torb, zv):
        assert pic.load_deviation <= 2e-4 * other.load_deviation
    assert pic.load_deviation <= 5e-5  # 1.23e-5 m
    # The swing after the stop: a small fraction of per-axis TORB's, in both planes
    # (3.6e-4 and 1.6e-4 measured). ZV on each axis stops the swing as well (it shapes
    # all five modes too): pic's is of the same order (2.5 and 0.72 times ZV's).
    for plane in range(2):
        assert pic.swing[plane] <= 1e-3 * torb.swing[plane]
        assert pic.swing[plane] <= 5.0 * zv.swing[plane]
    assert np.degrees(max(pic.swing)) <= 0.02
    # PIC leaves the linear modes at rest: its swing is of third order in the input, so
    # the planes' swings are as the cube of their shares of the move, (1 / 0.6)^3 = 4.63
    # (4.60 measured), not as the shares themselves (1.67).
    assert 4.0 <= pic.swing[0] / pic.swing[1] <= 5.2
    # The record: the trolley follows the planned path, from rest to rest.
    np.testing.assert_allclose(pic.trolley[0], START, atol=0)
    np.testing.assert_allclose(pic.trolley[-1], DIAGONAL, atol=1e-9)


def test_xy_run_record_is_consistent():
    run = rig_run('torb')
    move = planner('torb').plan(START, DIAGONAL)
    assert isinstance(move, XYMove) and run.move_time == move.duration
    assert run.t[-1] >= move.duration + WINDOW and run.phi.shape == (run.t.size, RIG.n)
    # Independently of the module: the lowest mass from the angles (trolley plus
    # sum l_j sin(angle_j) in each plane), its distance from the line by the 2-d cross
    # product, the swing as the largest angle inside the window.
    lengths = np.array(RIG.lengths)
    load = run.trolley + np.stack([np.sin(run.phi) @ lengths, np.sin(run.psi) @ lengths], -1)
    np.testing.assert_allclose(run.load, load, rtol=0, atol=1e-15)
    # The ideal drive keeps the trolley on the planned move at every sample.
    np.testing.assert_array_equal(run.trolley, move.sample(run.t)[0])
    u = np.subtract(DIAGONAL, START) / math.hypot(*np.subtract(DIAGONAL, START))
    q = load - START
    assert run.load_deviation == pytest.approx(np.max(np.abs(q[:, 0] * u[1] - q[:, 1] * u[0])),
                                               rel=1e-12)
    inside = (run.t >= move.duration) & (run.t <= move.duration + WINDOW)
    assert run.swing == (np.max(np.abs(run.phi[inside])), np.max(np.abs(run.psi[inside])))
    assert run.swing[0] > 0.1  # per-axis TORB leaves the load swinging (0.59 rad)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), goal=st.tuples(coordinate, coordinate))
def test_a_record_is_measured_over_its_samples(seed, goal):
    """Without the planned path the trolley's deviation is the samples' largest, no bound."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 3.0, 50))
    trolley, load = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    phi, psi = rng.normal(size=(50, 3)), rng.normal(size=(50, 2))
    run = measure_xy(planner('torb'), 1.5, t, trolley, load, phi, psi, START, goal, 1.0,
                     left_out=0.25, input='trajectory')
    d = across_line(trolley, START, goal)
    assert run.trolley_deviation.value == np.max(d)
    assert run.trolley_deviation.time == t[np.argmax(d)]
    assert math.isnan(run.trolley_deviation.bound)
    assert run.load_deviation == np.max(across_line(load, START, goal))
    assert run.swing == swing_after_xy(t, phi, psi, 1.5, 1.0)
    assert (run.method, run.straight, run.left_out, run.input) == ('torb', False, 0.25,
                                                                   'trajectory')
