"""Benchmark the plant integrators on the quintuple rig: interpreted, compiled, solve_ivp.

Simulates the Table 1 rig (five links) at 1 kHz under a 1 Hz, 0.9 m/s^2 sine acceleration
(with its exact velocity and position as the setpoint), for both models: the ideal drive
(fixed-trolley model, the trolley acceleration prescribed) and the servo drive (coupled
model: a 0.5 kg trolley, 30 rad/s loop). Side by side, in one run:

* RK4, interpreted: the same kernels run with ``NUMBA_DISABLE_JIT=1`` in a subprocess
  (the pure-Python baseline; 1 s simulated, it is slow);
* RK4, compiled: :meth:`Plant.simulate` (the whole loop in numba);
* RK4 per node step: :meth:`Plant.step` called from Python once per 1 ms, as plant_node
  does (2 s simulated);
* solve_ivp RK45 at rtol 1e-8 on the compiled right-hand side, reading the samples
  through linear interpolation as RK4 does.

Prints the real-time factor (simulated over wall time) of each, its ratio to the
interpreted baseline, and the max angle error against DOP853 at rtol 1e-12, atol 1e-14 on
the exact sine. The first call of each compiled kernel is made before timing (with
``cache=True`` it loads from the cache, so only the first run on a machine compiles).

Run from the repository root: ``python bench/bench_plant.py``.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

# Benchmark the working tree, also when the package is not installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from shaped_cmd_ros.plant.drive import Plant, Reference, Servo  # noqa: E402
from shaped_cmd_ros.plant.pendulum import Pendulum  # noqa: E402

RIG = Pendulum(masses=(0.21, 0.11, 0.21, 0.11, 0.11), lengths=(0.15, 0.15, 0.10, 0.10, 0.10))
PLANTS = {'ideal drive (fixed trolley)': Plant(RIG),
          'servo drive (coupled)': Plant(RIG, Servo(trolley_mass=0.5, bandwidth=30.0))}
DURATION = 10.0  # simulated time [s]
INTERPRETED = 1.0  # simulated time of the interpreted baseline [s]
NODE_STEPS = 2000
DT = 1e-3  # sample period [s]
AMPLITUDE, FREQUENCY = 0.9, 2.0 * np.pi  # [m/s^2], [rad/s]


def setpoint(t):
    """Return the sine move's position, velocity and acceleration at t [s]."""
    a, w = AMPLITUDE, FREQUENCY
    return (a / w * (t - np.sin(w * t) / w), a / w * (1.0 - np.cos(w * t)), a * np.sin(w * t))


def timed_simulate(plant, seconds):
    """Return (states, wall time [s]) of Plant.simulate over ``seconds``."""
    t = np.arange(round(seconds / DT) + 1) * DT
    samples = setpoint(t)
    start = time.perf_counter()
    states = plant.simulate(t, *samples)
    return states, time.perf_counter() - start


def solve_ivp_run(plant, t, reference, method, rtol, atol):
    """Integrate with solve_ivp on Plant.derivative; return states, wall time, RHS calls."""
    def rhs(s, y):
        return plant.derivative(y, Reference(*reference(s)))

    start = time.perf_counter()
    sol = solve_ivp(rhs, (t[0], t[-1]), plant.simulate(t[:1], *setpoint(t[:1]))[0],
                    method=method, rtol=rtol, atol=atol, t_eval=t)
    wall = time.perf_counter() - start
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.y.T, wall, sol.nfev


def interpreted_wall(name):
    """Return the wall time of the interpreted RK4 over INTERPRETED seconds (subprocess)."""
    env = dict(os.environ, NUMBA_DISABLE_JIT='1')
    out = subprocess.run([sys.executable, __file__, '--interpreted', name], env=env,
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)['wall']


def node_step_wall(plant):
    """Return the wall time of NODE_STEPS calls of Plant.step, as the node makes them."""
    state = plant.simulate([0.0], *setpoint(np.zeros(1)))[0]
    plant.step(state, Reference(0.0, 0.0, 0.0), DT)  # load the compiled kernel
    start = time.perf_counter()
    for k in range(NODE_STEPS):
        state = plant.step(state, Reference(*map(float, setpoint(k * DT))), DT)
    return time.perf_counter() - start


def main():
    """Run the benchmark and print the table."""
    t = np.arange(round(DURATION / DT) + 1) * DT
    samples = setpoint(t)
    n = RIG.n
    print(f'Quintuple rig, RK4 at {1 / DT:g} Hz; RTF = simulated / wall time; error = max '
          '|dtheta| against DOP853')
    for name, plant in PLANTS.items():
        timed_simulate(plant, 0.01)  # load the compiled kernels
        reference, _, _ = solve_ivp_run(plant, t, setpoint, 'DOP853', 1e-12, 1e-14)
        ours, wall = timed_simulate(plant, DURATION)
        ivp, wall_ivp, calls = solve_ivp_run(
            plant, t, lambda s: [np.interp(s, t, x) for x in samples], 'RK45', 1e-8, 1e-10)
        rows = [('RK4 interpreted (baseline)', INTERPRETED / interpreted_wall(name), None),
                ('RK4 compiled, simulate', DURATION / wall,
                 np.abs(ours[:, 2:2 + n] - reference[:, 2:2 + n]).max()),
                ('RK4 compiled, step per sample', NODE_STEPS * DT / node_step_wall(plant), None),
                (f'solve_ivp RK45 rtol 1e-8 ({calls} RHS)', DURATION / wall_ivp,
                 np.abs(ivp[:, 2:2 + n] - reference[:, 2:2 + n]).max())]
        print(f'\n{name}')
        print(f'{"method":<40}{"RTF":>10}{"x baseline":>12}{"error [rad]":>13}')
        for label, rtf, error in rows:
            text = '-' if error is None else f'{error:.2e}'
            print(f'{label:<40}{rtf:>10.1f}{rtf / rows[0][1]:>12.1f}{text:>13}')


if __name__ == '__main__':
    if sys.argv[1:2] == ['--interpreted']:
        _, wall = timed_simulate(PLANTS[sys.argv[2]], INTERPRETED)
        print(json.dumps({'wall': wall}))
    else:
        main()
