"""Two axes: straight-line and in-step PIC/WIC moves, and the x-y pendulum to first order.

The spherical pendulum is written here from the mass positions alone, independent of the
planar model, and linearised numerically (complex-step derivatives).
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
from test_move import sampling_bound

from shaped_cmd_ros.analysis import sample_times
from shaped_cmd_ros.config import PlantConfig, ShaperConfig, load_params_file
from shaped_cmd_ros.planners import make_planner
from shaped_cmd_ros.planners.xy import (
    AxisLimits,
    PerAxisPlanner,
    XYPlanner,
    build,
    same_design,
    scaled,
)
from shaped_cmd_ros.plant.drive import Plant, Reference, Servo
from shaped_cmd_ros.plant.pendulum import Pendulum, linearize, make_state
from shaped_cmd_ros.plant.xy import Gantry, joint_names, load_position, simulate_xy
from shaped_cmd_ros.residual import residual

QUINTUPLE = os.path.join(installed.CONFIG, 'quintuple_pendulum.yaml')
SINGLE = os.path.join(installed.CONFIG, 'single_pendulum.yaml')
CFG = ShaperConfig.from_values(load_params_file(QUINTUPLE, 'shaper'))
CFG_SINGLE = ShaperConfig.from_values(load_params_file(SINGLE, 'shaper'))
PLANT = PlantConfig.from_values(load_params_file(QUINTUPLE, 'plant'))
RIG = Pendulum(PLANT.masses, PLANT.lengths, PLANT.gravity)
RATE = CFG.sample_rate
_planners = {}


def planner(cfg):
    if cfg not in _planners:
        _planners[cfg] = make_planner(cfg)
    return _planners[cfg]


@lru_cache(maxsize=None)
def in_step():
    """Return the planner of the rig's modes on x and the single pendulum's on y."""
    return build(CFG, CFG_SINGLE)


def check_axis(pl, move, limits, modes, start, goal):
    """One axis: from rest at start to rest at goal, within its limits, zero residual."""
    assert move.position == start and move.end_position == goal and move.end_velocity == 0.0
    v_peak, a_peak = peaks(move)
    assert v_peak <= limits.max_velocity * (1 + 1e-9)
    assert a_peak <= limits.max_acceleration * (1 + 1e-9)
    shaped = [abs(s.dv) for s in move.segments if hasattr(s, 'dv')]
    if max(shaped, default=0.0) > 0.0:
        a = move.sample(sample_times(move.duration, RATE))[2]
        r = residual(a, 1.0 / RATE, modes, velocity=max(shaped), hold='foh')
        assert np.max(r) <= sampling_bound(pl, move, 1.0 / RATE)
    return v_peak / limits.max_velocity, a_peak / limits.max_acceleration


# Coordinates of a metre or so, or exactly 0: a subnormal distance (5e-324 m, which
# hypothesis found) has no velocity to normalise a residual by.
coordinate = st.floats(-2.0, 2.0).filter(lambda x: x == 0.0 or abs(x) > 1e-9)
points = st.tuples(coordinate, coordinate)
limits = st.builds(AxisLimits, st.floats(0.05, 0.6), st.floats(0.2, 2.0))


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(start=points, goal=points, lx=limits, ly=limits)
def test_a_straight_move_keeps_to_the_line_and_each_axis_to_its_limits(start, goal, lx, ly):
    pl = planner(CFG)
    xy = XYPlanner(pl, pl, (lx, ly))
    move = xy.plan(start, goal)
    assert move.x.duration == move.y.duration
    ratios = [check_axis(pl, m, lim, CFG.modes, s, g)
              for m, lim, s, g in zip((move.x, move.y), (lx, ly), start, goal, strict=True)]
    d = np.subtract(goal, start)
    distance = math.hypot(*d)
    if distance == 0.0:
        assert move.duration == 0.0
        return
    # The trolley path is the line: the deviation across it is rounding.
    u = d / distance
    p = move.sample(np.linspace(0.0, move.duration, 5001))[0] - start
    across = np.abs(p[:, 0] * u[1] - p[:, 1] * u[0])
    assert np.max(across) <= 1e-15 * max(1.0, distance, *np.abs(start))
    # The common move is scaled as far as the limits allow: a long move (it cruises at
    # its U) has one axis at one of its limits.
    segments = move.x.segments if abs(u[0]) >= abs(u[1]) else move.y.segments
    if len(segments) == 3:
        assert max(max(r) for r in ratios) == pytest.approx(1.0, rel=1e-9)


def test_deviation_from_the_line_measured():
    """The largest deviation across the line of a diagonal move, 1 m by 0.7 m."""
    pl = planner(CFG)
    move = XYPlanner(pl, pl, (AxisLimits(0.3, 0.9), AxisLimits(0.2, 0.5))).plan(
        (0.1, -0.2), (1.1, 0.5))
    p = move.sample(np.linspace(0.0, move.duration, 100_001))[0] - (0.1, -0.2)
    u = np.array([1.0, 0.7]) / math.hypot(1.0, 0.7)
    worst = np.max(np.abs(p[:, 0] * u[1] - p[:, 1] * u[0]))
    assert worst <= 4 * np.finfo(float).eps  # 3.3e-16 m measured: rounding


@pytest.mark.slow
@settings(max_examples=30, deadline=None)
@given(start=points, goal=points)
def test_different_modes_per_axis_finish_together(start, goal):
    xy = in_step()
    assert not xy.straight
    move = xy.plan(start, goal)
    for m, cfg, s, g in zip((move.x, move.y), (CFG, CFG_SINGLE), start, goal, strict=True):
        check_axis(planner(cfg), m, AxisLimits(cfg.max_velocity, cfg.max_acceleration),
                   cfg.modes, s, g)
    if start[0] != goal[0] and start[1] != goal[1]:
        assert move.x.duration == pytest.approx(move.y.duration, abs=1e-12)
    alone = max(planner(c).plan(s, g).duration
                for c, s, g in zip((CFG, CFG_SINGLE), start, goal, strict=True))
    assert move.duration == pytest.approx(alone, abs=1e-12)  # the slower axis sets it


def test_build_shares_one_design_for_the_same_modes():
    xy = build(CFG, slow_axis())
    assert xy.straight and xy.limits[1] == AxisLimits(0.2, 0.9)
    with pytest.raises(ValueError, match="different methods: 'pic' and 'torb'"):
        build(CFG, CFG.for_method('torb'))
    with pytest.raises(ValueError, match='goal: expected two finite numbers'):
        xy.plan((0.0, 0.0), (1.0, math.nan))


def test_every_option_of_the_method_decides_whether_the_design_is_shared():
    """The registry's options of the method decide, not a list of our own.

    A damping band on y alone is a design of its own (in step); other limits are not
    (straight).
    """
    single = load_params_file(SINGLE, 'shaper')
    banded = ShaperConfig.from_values({**single, 'damping_tolerance': 0.05})
    slower = ShaperConfig.from_values({**single, 'max_velocity': 0.1})
    assert same_design(CFG_SINGLE, slower) and build(CFG_SINGLE, slower).straight
    assert not same_design(CFG_SINGLE, banded)
    assert not build(CFG_SINGLE, banded).straight
    longer = ShaperConfig.from_values({**single, 'max_command_length': 30.0})
    assert not same_design(CFG_SINGLE, longer)


def test_other_methods_plan_each_axis_on_its_own():
    torb_x, torb_y = CFG.for_method('torb'), slow_axis('torb')
    xy = build(torb_x, torb_y)
    assert isinstance(xy, PerAxisPlanner) and not xy.straight and xy.method == 'torb'
    move = xy.plan((0.0, 0.5), (1.0, 0.75))
    alone = (make_planner(torb_x).plan(0.0, 1.0), make_planner(torb_y).plan(0.5, 0.75))
    assert move.x.segments == alone[0].segments and move.y.segments == alone[1].segments
    assert move.duration == max(m.duration for m in alone)
    p, v, a = move.sample(np.array([0.0, move.duration + 1.0]))
    np.testing.assert_array_equal(p, [[0.0, 0.5], [1.0, 0.75]])  # from rest, to rest
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(a[1], 0.0)


def slow_axis(method: str = 'pic') -> ShaperConfig:
    """Return the quintuple rig's shaper as a y axis of lower max_velocity, at 0.5 m."""
    return ShaperConfig.from_values({**load_params_file(QUINTUPLE, 'shaper'), 'method': method,
                                     'max_velocity': 0.2, 'initial_position': 0.5})


# -- the plant ------------------------------------------------------------------------

def positions(p, phi, psi):
    """Return the mass positions (..., N, 3) of the spherical pendulum, trolley at 0."""
    lengths = np.array(p.lengths)
    e = np.stack([np.sin(phi) * np.cos(psi), np.sin(psi), -np.cos(phi) * np.cos(psi)], -1)
    return np.cumsum(lengths[:, None] * e, axis=-2)


def jacobian(p, q, h=1e-30):
    """Return d r_k / d q (N, 3, 2N) at q = (phi, psi) by complex step: exact to rounding."""
    n = p.n
    steps = q + 1j * h * np.eye(2 * n)
    r = positions(p, steps[:, :n], steps[:, n:])  # (2N, N, 3)
    return np.moveaxis(np.imag(r) / h, 0, -1)


def spherical_linear(p, q):
    """Return the mass matrix M(q), stiffness (Hessian of V) and input matrix at q.

    ``M q'' + ... + dV/dq = B (u_x'', u_y'')``; the Hessian by central differences of the
    complex-step gradient of V = g sum m_k z_k (error O(h^2), 1e-10 relative here).
    """
    m = np.array(p.masses)
    jac = jacobian(p, q)  # (N, 3, 2N)
    mass = np.einsum('k,kia,kib->ab', m, jac, jac)
    inputs = -np.einsum('k,kia->ai', m, jac[:, :2, :])

    def grad_v(x):
        return p.gravity * np.einsum('k,ka->a', m, jacobian(p, x)[:, 2, :])

    h = 1e-5
    hess = np.array([(grad_v(q + h * e) - grad_v(q - h * e)) / (2 * h)
                     for e in np.eye(2 * p.n)])
    return mass, 0.5 * (hess + hess.T), inputs


def test_the_spherical_pendulum_is_two_planar_ones_to_first_order():
    n = RIG.n
    mass, stiffness, inputs = spherical_linear(RIG, np.zeros(2 * n))
    m0, k0, _, b0 = linearize(RIG)
    x, y = slice(0, n), slice(n, 2 * n)
    # At rest: no term couples the x angles (phi) to the y angles (psi) ...
    assert np.max(np.abs(mass[x, y])) <= 1e-15 and np.max(np.abs(stiffness[x, y])) <= 1e-9
    assert np.max(np.abs(inputs[x, 1])) <= 1e-15 and np.max(np.abs(inputs[y, 0])) <= 1e-15
    # ... and each plane is the planar model of Eq. 22.
    for block in (x, y):
        np.testing.assert_allclose(mass[block, block], m0, rtol=1e-14, atol=0)
        np.testing.assert_allclose(stiffness[block, block], k0, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(inputs[x, 0], b0, rtol=1e-14)
    np.testing.assert_allclose(inputs[y, 1], b0, rtol=1e-14)
    # Away from rest the coupling grows as the square of the angles: second order, so a
    # coupling term of the equations (times an acceleration or an angle) is third order.
    direction = np.random.default_rng(2).uniform(-1.0, 1.0, 2 * n)
    cross = []
    for eps in (1e-2, 5e-3):
        mass, stiffness, inputs = spherical_linear(RIG, eps * direction)
        cross.append((np.max(np.abs(mass[x, y])), np.max(np.abs(stiffness[x, y])),
                      np.max(np.abs(inputs[y, 0]))))  # u_y'' never reaches a phi at all
    ratio = np.array(cross[0]) / np.array(cross[1])
    np.testing.assert_allclose(ratio, 4.0, rtol=0.02)


def straight_run(acceleration):
    """Return (move, t, states, load) of a diagonal PIC move on the two planar pendulums."""
    pl = planner(CFG)
    xy = XYPlanner(pl, pl, (AxisLimits(0.3, acceleration),) * 2)
    move = xy.plan(START, GOAL)
    t = np.arange(0.0, move.duration + 3.0, 1e-3)
    a = move.sample(t)[2]
    states = simulate_xy(RIG, t, a[:, 0], a[:, 1])
    return move, t, states, load_position(RIG, *states)


START, GOAL = np.array([0.0, 0.0]), np.array([0.8, 0.6])
DIRECTION = (GOAL - START) / 1.0


def test_a_straight_pic_move_on_two_planar_pendulums_keeps_the_load_on_the_line():
    # To first order the load's swing on each axis is its share u_i of the path's swing:
    # the load stays on the line. The planar models' own nonlinear terms bend it by the
    # cube of the swing angle: across / swing shrinks as the swing squared.
    relative, swings = [], []
    for acceleration in (0.9, 0.45):
        move, t, states, load = straight_run(acceleration)
        across = np.abs((load - START) @ np.array([DIRECTION[1], -DIRECTION[0]]))
        swing = np.max(np.hypot(*(load - move.sample(t)[0]).T))
        relative.append(np.max(across) / swing)
        swings.append(swing)
    assert swings[0] > 0.03  # the move does swing the load, by 0.045 m
    assert relative[0] <= 1e-3  # 2.2e-4 measured: 9.8e-6 m across the line
    # Half the acceleration, half the swing: a quarter of the relative deviation (3.3
    # measured; a first-order effect would give 1).
    assert 3.0 <= relative[0] / relative[1] <= 5.0


def test_a_straight_pic_move_leaves_little_swing_on_either_axis():
    move, t, states, _ = straight_run(0.9)
    # Shaped on both axes: the swing left after the move is a small fraction of an
    # unshaped (TORB) move's along the same line, on each axis.
    torb = make_planner(CFG.for_method('torb')).plan(0.0, 1.0)
    unshaped = [scaled(torb, ui, s, g) for ui, s, g in zip(DIRECTION, START, GOAL, strict=True)]
    t2 = np.arange(0.0, torb.duration + 3.0, 1e-3)
    ref = simulate_xy(RIG, t2, *(m.sample(t2)[2] for m in unshaped))
    for axis in range(2):
        after = states[axis][t > move.duration + 0.5, 2:2 + RIG.n]
        ref_after = ref[axis][t2 > torb.duration + 0.5, 2:2 + RIG.n]
        assert np.max(np.abs(after)) <= 0.05 * np.max(np.abs(ref_after))


def test_the_gantry_steps_each_axis_on_its_own_and_lays_out_joint_states():
    plant = Plant(RIG, Servo(0.5, 30.0))
    n = RIG.n
    assert joint_names(n, 1) == ['trolley'] + [f'theta_{i}' for i in range(1, n + 1)]
    assert joint_names(2, 2) == ['trolley_x', 'trolley_y', 'theta_x_1', 'theta_x_2',
                                 'theta_y_1', 'theta_y_2']
    rng = np.random.default_rng(4)
    states = rng.uniform(-0.3, 0.3, (2, 2 + 2 * n))
    references = (Reference(0.1, 0.2, 0.5), Reference(-0.2, 0.0, -0.3))
    gantry = Gantry(plant, 2)
    after = gantry.step(states, references, 1e-3)
    for axis in range(2):  # each axis the planar plant under its own reference
        np.testing.assert_array_equal(after[axis], plant.step(states[axis], references[axis],
                                                              1e-3))
    position, velocity = gantry.joint_state(after)
    assert gantry.names == joint_names(n, 2) and len(position) == len(velocity) == 2 + 2 * n
    # Trolleys x, y, then the angles of x, then of y; rates likewise.
    assert position == [*after[:, 0], *after[0, 2:2 + n], *after[1, 2:2 + n]]
    assert velocity == [*after[:, 1], *after[0, 2 + n:], *after[1, 2 + n:]]
    one = Gantry(plant)  # one axis: the planar state's own order, [u, theta], [u', theta']
    assert one.joint_state(states[:1]) == ([states[0, 0], *states[0, 2:2 + n]],
                                           [states[0, 1], *states[0, 2 + n:]])
    np.testing.assert_array_equal(gantry.rest((0.25, -0.5)), [make_state(RIG, u=0.25),
                                                              make_state(RIG, u=-0.5)])
    with pytest.raises(ValueError, match='axes: expected 1 or 2, got 3'):
        Gantry(plant, 3)
    with pytest.raises(ValueError, match=r'positions: expected 1, got \[0.0, 0.0\]'):
        one.rest([0.0, 0.0])


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 6), axes=st.integers(1, 2), seed=st.integers(0, 2 ** 32 - 1))
def test_every_joint_states_name_carries_its_own_value(n, axes, seed):
    """``trolley[_a]`` is axis a's u, ``theta[_a]_k`` its cable k's angle, rates alike."""
    gantry = Gantry(Plant(Pendulum([1.0] * n, [0.5] * n)), axes)
    states = np.random.default_rng(seed).normal(size=(axes, 2 + 2 * n))
    position, velocity = gantry.joint_state(states)
    assert len(gantry.names) == len(position) == len(velocity) == axes * (n + 1)
    for name, q, v in zip(gantry.names, position, velocity, strict=True):
        kind, *rest = name.split('_')
        axis = 'xy'.index(rest.pop(0)) if axes == 2 else 0
        row = states[axis]
        if kind == 'trolley':
            assert not rest and (q, v) == (row[0], row[1])
        else:
            k = int(rest[0])
            assert kind == 'theta' and (q, v) == (row[1 + k], row[1 + n + k])
    # And back, exactly: the recorded joint_states give the states (states_of).
    back = gantry.states_of([position, position], [velocity, velocity])
    assert back.shape == (2, axes, 2 + 2 * n) and np.array_equal(back[1], states)


def test_states_of_refuses_a_record_of_another_layout():
    gantry = Gantry(Plant(Pendulum([1.0, 1.0], [0.5, 0.5])), 2)
    with pytest.raises(ValueError, match=r'expected \(K, 6\)'):
        gantry.states_of(np.zeros((3, 5)), np.zeros((3, 5)))
