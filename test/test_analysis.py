"""Sensitivity analysis: the band function, the paper's figures, and design --compare."""

import json
import os

import installed
import numpy as np
import pytest
from families import FAMILY, PIC

from shaped_cmd_ros.analysis import accelerate_part, band, sweep
from shaped_cmd_ros.cli import design as design_cli
from shaped_cmd_ros.commands import impulse
from shaped_cmd_ros.design import design_shaped, speed_ratio
from shaped_cmd_ros.modes import Modes, sloshing_modes
from shaped_cmd_ros.planners.shaped import ShapedPlanner
from shaped_cmd_ros.planners.torb import TorbPlanner
from shaped_cmd_ros.plant.pendulum import Pendulum, linear_modes

MASSES = (0.21, 0.11, 0.21, 0.11, 0.11)
LENGTHS = (0.15, 0.15, 0.10, 0.10, 0.10)
W, H, ZETA = 0.2, 0.02, 0.01


def shaped(method, modes, v, a, tau=0.0, derivative=None):
    d = design_shaped(FAMILY[method], modes, v, a, tau, derivative)
    return accelerate_part(ShapedPlanner(method, d.shape, d.tau, d.velocity))


def connected_band(x, y, level=0.05):
    """Brute force: the grid interval around x = 1 where y <= level."""
    i = int(np.argmin(np.abs(x - 1.0)))
    lo = hi = i
    while lo > 0 and y[lo - 1] <= level:
        lo -= 1
    while hi < x.size - 1 and y[hi + 1] <= level:
        hi += 1
    return x[lo], x[hi]


def test_band_of_zv_matches_its_closed_form():
    """One undamped mode: after ZV-shaped TORB the residual is |cos(pi r / 2) sinc(r w T)|."""
    omega, v, a = 3.0, 0.3, 0.9
    pl = TorbPlanner('zv', v, a, impulse.zv(omega, 0.0))
    ratios = np.linspace(0.8, 1.2, 4001)

    def closed(r):
        return np.abs(np.cos(np.pi * r / 2) * np.sinc(r * omega * (v / a) / 2 / np.pi))

    part = accelerate_part(pl)
    np.testing.assert_allclose(sweep(part, Modes([omega]).scaled, ratios), closed(ratios),
                               atol=1e-12)
    b = band(lambda r: sweep(part, Modes([omega]).scaled, r))
    lo, hi = connected_band(ratios, closed(ratios))
    assert b.low == pytest.approx(lo, abs=2e-4) and b.high == pytest.approx(hi, abs=2e-4)


def test_empty_band_and_span_edges():
    assert band(lambda r: np.full(np.shape(r), 0.5)).width == 0.0
    b = band(lambda r: np.zeros(np.shape(r)), span=(0.7, 1.3))
    assert (b.low, b.high) == (0.7, 1.3)


def test_band_edges_of_a_known_curve():
    """|r - 1| / 2 + 0.01 (r - 1)^2 crosses 5 % at 1 - 0.0998 and 1 + 0.0998: to 1e-5."""
    def curve(r):
        return 0.5 * np.abs(r - 1.0) + 0.01 * (r - 1.0) ** 2

    edge = (-0.5 + np.sqrt(0.25 + 4 * 0.01 * 0.05)) / (2 * 0.01)
    b = band(curve)
    assert b.low == pytest.approx(1.0 - edge, abs=1e-5)
    assert b.high == pytest.approx(1.0 + edge, abs=1e-5)
    assert curve(np.array([b.low, b.high])).max() <= 0.05  # the edges are inside


def rig_modes(factor):
    lengths = (LENGTHS[0] * factor,) + LENGTHS[1:]
    return linear_modes(Pendulum(MASSES, lengths))


@pytest.mark.slow
def test_quintuple_pendulum_cable_length_band_fig14a():
    """Paper Fig. 14a: tau = 1.12 s stays under 5 % for about 0.9 <= l1/l1nom <= 1.15.

    Ours, worst mode over U / omega: 0.862 .. 1.134; Eq. 17 sum as % of TORB: 0.796 .. 1.231.
    """
    nominal = rig_modes(1.0).as_modes()
    f = np.linspace(0.6, 1.4, 801)
    for method in ('pic', 'wic'):
        part = shaped(method, nominal, 0.3, 0.9, tau=1.12)
        worst = sweep(part, lambda x: rig_modes(x).as_modes(), f)
        lo, hi = connected_band(f, worst)
        assert 0.85 <= lo <= 0.9 and 1.12 <= hi <= 1.16
        torb = accelerate_part(TorbPlanner('torb', 0.3, 0.9))
        eq17 = sweep(part, lambda x: rig_modes(x).as_modes(), f,
                     lambda x: rig_modes(x).participation)
        eq17_torb = sweep(torb, lambda x: rig_modes(x).as_modes(), f,
                          lambda x: rig_modes(x).participation)
        lo, hi = connected_band(f, eq17 / eq17_torb)
        assert 0.78 <= lo <= 0.82 and 1.2 <= hi <= 1.25


def slosh_forcing(n, depth):
    i = np.arange(1, n + 1)
    return 4 * W / (np.pi ** 2 * (2 * i - 1) ** 2 * np.cosh((2 * i - 1) * np.pi * depth / W))


def eq17_percent_of_torb(part, n, f):
    torb = accelerate_part(TorbPlanner('torb', 0.2, 1.0))

    def modes(x):
        return sloshing_modes(W, H * x, n, ZETA)

    def weights(x):
        return slosh_forcing(n, H * x)

    return sweep(part, modes, f, weights) / sweep(torb, modes, f, weights)


@pytest.mark.slow
def test_container_zero_derivative_is_flatter_fig7a():
    """Fig. 7a: ZV on five modes vs ZVD (three modes + Eq. 18 at the fundamental), same tau.

    Paper: 0.90 .. 1.12 without, 0.7 .. 1.4 with. Ours at tau = 1.0 s, Eq. 17 over nine
    modes as % of TORB: 0.92 .. 1.085 without, 0.78 .. 1.28 with.
    """
    m5 = sloshing_modes(W, H, 5, ZETA)
    f = np.linspace(0.5, 1.5, 401)
    plain = eq17_percent_of_torb(shaped('pic', m5, 0.2, 1.0, 1.0), 9, f)
    robust = eq17_percent_of_torb(
        shaped('pic', sloshing_modes(W, H, 3, ZETA), 0.2, 1.0, 1.0, Modes(m5.omega[:1], ZETA)),
        9, f)
    lo_p, hi_p = connected_band(f, plain)
    lo_r, hi_r = connected_band(f, robust)
    assert hi_r - lo_r > 2.5 * (hi_p - lo_p)
    assert 0.9 <= lo_p <= 0.94 and 1.07 <= hi_p <= 1.1
    assert 0.75 <= lo_r <= 0.8 and 1.25 <= hi_r <= 1.3


@pytest.mark.slow
def test_container_virtual_frequencies_widen_the_band_fig7b():
    """Fig. 7b: three modes, tau = 1.60 s, plus virtual fundamentals at 0.5 h and 1.5 h.

    Ours, Eq. 17 over nine modes as % of TORB: 0.85 .. 1.255 without, 0.74 .. >= 1.5 with.
    (The worst-mode measure narrows instead: the second and third modes pay for it.)
    """
    m3 = sloshing_modes(W, H, 3, ZETA)
    virtual = Modes([sloshing_modes(W, 0.5 * H, 1).omega[0],
                     sloshing_modes(W, 1.5 * H, 1).omega[0]], ZETA)
    f = np.linspace(0.5, 1.5, 401)
    plain = eq17_percent_of_torb(shaped('pic', m3, 0.2, 1.0, 1.6), 9, f)
    wide = eq17_percent_of_torb(shaped('pic', m3 + virtual, 0.2, 1.0, 1.6), 9, f)
    lo_p, hi_p = connected_band(f, plain)
    lo_w, hi_w = connected_band(f, wide)
    assert lo_w < lo_p - 0.08 and hi_w > hi_p + 0.2


@pytest.mark.slow
def test_compare_lists_every_method(capsys):
    code = design_cli.main(['--compare', '--json', '--goal', '0.55', '--ros-args',
                            '--params-file', os.path.join(installed.CONFIG,
                                                          'quintuple_pendulum.yaml'),
                            '-p', 'max_jerk:=20.0'])
    rows = json.loads(capsys.readouterr().out)
    assert code == 0
    by = {r['method']: r for r in rows}
    assert set(by) == {'pic', 'wic', 'torb', 'zv', 'zvd', 'ei', 'ruckig'}
    assert by['torb']['ratio_to_torb'] == 1.0
    for name in ('pic', 'wic', 'zv', 'zvd'):
        assert by[name]['residual_percent'] < 1e-9
    assert by['pic']['move_time'] < by['zv']['move_time'] < by['zvd']['move_time']
    assert by['zvd']['band_high'] - by['zvd']['band_low'] > by['zv']['band_high'] - by['zv'][
        'band_low']
    assert by['torb']['peak_jerk'] == float('inf') and by['ruckig']['peak_jerk'] == 20.0


@pytest.mark.slow
def test_plots_are_written(tmp_path, capsys):
    for args in (['--plot', str(tmp_path / 'one.png')],
                 ['--compare', '--plot', str(tmp_path / 'all.png')]):
        assert design_cli.main(args + ['--goal', '0.3', '--ros-args', '--params-file',
                                       os.path.join(installed.CONFIG,
                                                    'single_pendulum.yaml')]) == 0
    assert (tmp_path / 'one.png').stat().st_size > 10000
    assert (tmp_path / 'all.png').stat().st_size > 10000


@pytest.mark.parametrize('distance', [10.0, 1.0])
def test_summary_cruise_and_residual_are_those_of_the_move(distance):
    """cruise_velocity is the move's cruise, residual_percent is over a step of it.

    An explicit length whose velocity dips below zero (min G = -0.138) has its peak
    speed (in the decelerate segment) 1.138 x its cruise velocity. With every mode 3 %
    off, the move leaves ``V z (exp(lambda (tau + c)) - 1)`` in a mode (accelerate part z
    per unit velocity change, cruise c), which the summary of the sampled move matches
    to 1e-3 at 5 kHz, normalised by the cruise V and not by the peak.
    """
    from shaped_cmd_ros.analysis import summarize
    from shaped_cmd_ros.commands.shape import normalised_amplitude, residual_rows

    design_modes = Modes([1.0, 1.01, 3.0], 0.05)
    d = design_shaped(PIC, design_modes, 0.4, 4.6, command_length=5.75)
    pl = ShapedPlanner('pic', d.shape, d.tau, d.velocity)
    move = pl.plan(0.0, distance)
    true = design_modes.scaled(1.03)
    s = summarize(pl, move, true, 5000.0)
    cruise = min(d.velocity, distance / d.tau)
    assert s['cruise_velocity'] == pytest.approx(cruise, rel=1e-12)
    assert s['design_cruise_velocity'] == d.velocity
    # The peak is sampled at 5 kHz: below the exact one by max|a'| dt^2 / 8, ~1e-9.
    assert s['peak_velocity'] == pytest.approx(cruise * speed_ratio(d.shape), rel=1e-6)
    assert s['peak_velocity'] > 1.1 * cruise
    z = residual_rows(d.shape.basis, true, d.tau) @ d.shape.coefficients
    coast = move.duration - 2 * d.tau
    left = normalised_amplitude(z * (np.exp(true.poles * (d.tau + coast)) - 1.0), true.zeta)
    assert np.max(left) > 1e-3
    assert s['residual_percent'] == pytest.approx(100.0 * np.max(left), rel=1e-3)
