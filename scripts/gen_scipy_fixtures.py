#!/usr/bin/env python3
"""Generate the SciPy reference fixtures for the Butterworth filters (tests/data/scipy/).

Run from anywhere:  python3 scripts/gen_scipy_fixtures.py
Installs scipy==1.17.* and numpy from PyPI if they are missing. Deterministic (seeded).

Writes (all floats as Python repr, i.e. shortest round-trip text):
  butter.csv        order,cutoff_hz,fs_hz,section,b0,b1,b2,a0,a1,a2
                    = scipy.signal.butter(order, cutoff_hz, fs=fs_hz, output='sos')
  filt_cases.csv    name,order,cutoff_hz,fs_hz,n,padlen,seed  (every case is also in butter.csv)
  filt_<name>.csv   x,sosfilt,sosfiltfilt   (sosfilt(sos, x), sosfiltfilt(sos, x) default padding)
  cli_input.csv     t,ax,ay,az,label  (the CLI integration test's input, fs = 1000 Hz)
  cli_expected_causal_o5_50.csv        all columns but t filtered with sosfilt, order 5, 50 Hz
                                       (label is not numeric: CLI is run with --columns ax,ay,az)
  cli_expected_zerophase_o4_20_ax_az.csv  columns ax,az filtered with sosfiltfilt, order 4, 20 Hz
"""
import csv
import importlib
import os
import subprocess
import sys


def ensure_deps():
    try:
        import numpy  # noqa: F401
        import scipy  # noqa: F401
        if not scipy.__version__.startswith("1.17."):
            raise ImportError(f"scipy {scipy.__version__} is not 1.17.*")
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", "scipy==1.17.*", "numpy"])
        importlib.invalidate_caches()


ensure_deps()
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy import signal  # noqa: E402

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "scipy")

# (cutoff_hz, fs_hz): default 50 Hz @ 1 kHz, very low, near Nyquist, other sample rates.
DESIGNS = [
    (50.0, 1000.0),
    (1.0, 1000.0),
    (0.05, 1000.0),
    (0.5, 1000.0),
    (10.0, 1000.0),
    (123.456, 1000.0),
    (250.0, 1000.0),
    (450.0, 1000.0),
    (499.0, 1000.0),
    (499.9, 1000.0),
    (3.0, 100.0),
    (20.0, 250.0),
    (1000.0, 8000.0),
    (5.0, 44100.0),
]
# Extra high orders (the contract allows up to 16).
HIGH_ORDER_DESIGNS = [(50.0, 1000.0), (1.0, 1000.0), (450.0, 1000.0)]

# name, order, cutoff_hz, fs_hz, n (None = padlen + extra), extra, amplitude, offset, seed
FILT_CASES = [
    ("o5_50_1000", 5, 50.0, 1000.0, 1000, 0, 1.0, 0.0, 1),
    ("o1_50_1000_short", 1, 50.0, 1000.0, None, 3, 1.0, 0.2, 2),
    ("o2_10_1000", 2, 10.0, 1000.0, 500, 0, 3.0, -1.0, 3),
    ("o3_250_1000_short", 3, 250.0, 1000.0, None, 1, 1.0, 0.0, 4),
    ("o4_450_1000", 4, 450.0, 1000.0, 300, 0, 2.0, 0.5, 5),
    ("o6_1_1000", 6, 1.0, 1000.0, 2000, 0, 1.0, 0.0, 6),
    ("o7_3_100", 7, 3.0, 100.0, 400, 0, 1.0, 0.0, 7),
    ("o8_50_1000_short", 8, 50.0, 1000.0, None, 5, 1.0, 0.0, 8),
    ("o8_123_1000_big", 8, 123.456, 1000.0, 700, 0, 1000.0, 250.0, 9),
    ("o5_0.5_1000", 5, 0.5, 1000.0, 3000, 0, 1.0, 0.3, 10),
]


def r(v):
    return repr(float(v))


def padlen_of(sos):
    ntaps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return 3 * ntaps


def test_signal(n, fs, amp, offset, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    f1 = fs / 40.0
    x = np.sin(2 * np.pi * f1 * t) + 0.3 * np.sin(2 * np.pi * (fs / 5.0) * t + 0.7) + 0.5 * rng.standard_normal(n)
    return amp * x + offset


def main():
    os.makedirs(OUT, exist_ok=True)
    designs = [(o, fc, fs) for o in range(1, 9) for (fc, fs) in DESIGNS]
    designs += [(o, fc, fs) for o in range(9, 17) for (fc, fs) in HIGH_ORDER_DESIGNS]
    with open(os.path.join(OUT, "butter.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["order", "cutoff_hz", "fs_hz", "section", "b0", "b1", "b2", "a0", "a1", "a2"])
        for order, fc, fs in designs:
            sos = signal.butter(order, fc, fs=fs, output="sos")
            for i, row in enumerate(sos):
                w.writerow([order, r(fc), r(fs), i] + [r(v) for v in row])

    with open(os.path.join(OUT, "filt_cases.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["name", "order", "cutoff_hz", "fs_hz", "n", "padlen", "seed"])
        for name, order, fc, fs, n, extra, amp, offset, seed in FILT_CASES:
            assert (order, fc, fs) in designs
            sos = signal.butter(order, fc, fs=fs, output="sos")
            padlen = padlen_of(sos)
            if n is None:
                n = padlen + extra
            x = test_signal(n, fs, amp, offset, seed)
            y = signal.sosfilt(sos, x)
            yy = signal.sosfiltfilt(sos, x)
            w.writerow([name, order, r(fc), r(fs), n, padlen, seed])
            with open(os.path.join(OUT, f"filt_{name}.csv"), "w", newline="") as g:
                wg = csv.writer(g, lineterminator="\n")
                wg.writerow(["x", "sosfilt", "sosfiltfilt"])
                for a, b, c in zip(x, y, yy):
                    wg.writerow([r(a), r(b), r(c)])

    # CLI fixtures.
    fs = 1000.0
    n = 400
    rng = np.random.default_rng(42)
    t = np.arange(n) / fs
    cols = {
        "ax": np.sin(2 * np.pi * 5 * t) + 0.2 * rng.standard_normal(n),
        "ay": 9.81 + 0.5 * np.cos(2 * np.pi * 80 * t) + 0.1 * rng.standard_normal(n),
        "az": 100.0 * rng.standard_normal(n),
    }
    labels = ["rest" if i < n // 2 else "swing" for i in range(n)]
    with open(os.path.join(OUT, "cli_input.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t", "ax", "ay", "az", "label"])
        for i in range(n):
            w.writerow([r(t[i]), r(cols["ax"][i]), r(cols["ay"][i]), r(cols["az"][i]), labels[i]])

    def write_expected(fname, filt, names):
        out = {k: (filt(v) if k in names else v) for k, v in cols.items()}
        with open(os.path.join(OUT, fname), "w", newline="") as f:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(["t", "ax", "ay", "az", "label"])
            for i in range(n):
                w.writerow([r(t[i]), r(out["ax"][i]), r(out["ay"][i]), r(out["az"][i]), labels[i]])

    sos5 = signal.butter(5, 50.0, fs=fs, output="sos")
    write_expected("cli_expected_causal_o5_50.csv", lambda v: signal.sosfilt(sos5, v), {"ax", "ay", "az"})
    sos4 = signal.butter(4, 20.0, fs=fs, output="sos")
    write_expected("cli_expected_zerophase_o4_20_ax_az.csv", lambda v: signal.sosfiltfilt(sos4, v), {"ax", "az"})

    with open(os.path.join(OUT, "README.md"), "w") as f:
        f.write(
            "# SciPy reference fixtures\n\n"
            f"Generated by `scripts/gen_scipy_fixtures.py` with scipy {scipy.__version__}, numpy {np.__version__}.\n"
            "Do not edit by hand; re-run the script. Floats are Python `repr` (round-trip exact).\n"
            "See the script's docstring for the files and their columns.\n"
        )


if __name__ == "__main__":
    main()
