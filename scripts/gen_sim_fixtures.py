#!/usr/bin/env python3
"""Reference fixture for the simulator's PCB 356A01 piezo model (vcan-sim/src/sensors.rs), from SciPy.

The accelerometer's discharge high-pass H(s) = tau_d s / (tau_d s + 1) is simulated with
scipy.signal.lsim, which treats the input as linear between samples (exactly the assumption of
the Rust discretisation). State space: x' = (u - x)/tau_d, y = u - x, started at steady state
x(0) = u(0) (a piezo sensor at rest shows no DC, so y(0) = 0).

Input (1 kHz, 4 s): 1 g of gravity present from the start, a 3 m/s^2 step at t = 0.5 s, a
0.2 Hz, 2 m/s^2 sine (well below the 0.32 Hz corner) and a 5 Hz, 1 m/s^2 sine.

Output: tests/data/sim/piezo_highpass.csv with columns t,u,y (repr floats).
Usage: python3 scripts/gen_sim_fixtures.py   (from the repository root; pip-installs scipy if missing)
"""
import importlib
import subprocess
import sys

for mod, pkg in [("numpy", "numpy"), ("scipy", "scipy")]:
    try:
        importlib.import_module(mod)
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", pkg])

import numpy as np
from scipy import signal

TAU_D = 0.5
DT = 1e-3
t = np.arange(0, 4000) * DT
u = 9.80665 + np.where(t >= 0.5, 3.0, 0.0) + 2.0 * np.sin(2 * np.pi * 0.2 * t) + 1.0 * np.sin(2 * np.pi * 5.0 * t)
sys_ss = signal.StateSpace([[-1.0 / TAU_D]], [[1.0 / TAU_D]], [[-1.0]], [[1.0]])
_, y, _ = signal.lsim(sys_ss, U=u, T=t, X0=[u[0]])

with open("tests/data/sim/piezo_highpass.csv", "w") as f:
    f.write("# scipy %s signal.lsim of tau_d s/(tau_d s + 1), tau_d = %r s, dt = %r s; see scripts/gen_sim_fixtures.py\n" % (__import__("scipy").__version__, TAU_D, DT))
    f.write("t,u,y\n")
    for ti, ui, yi in zip(t, u, y):
        f.write("%r,%r,%r\n" % (float(ti), float(ui), float(yi)))
print("wrote tests/data/sim/piezo_highpass.csv", len(t), "rows")
