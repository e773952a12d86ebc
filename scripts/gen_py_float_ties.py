#!/usr/bin/env python3
"""Exact-tie floats and Python's repr() of them: tests/data/py_float_ties.txt.

A double is an exact tie when its exact decimal expansion has one significant digit more than
its shortest round-trip representation and that digit is 5: both shortest candidates are then
equally near and Python (David Gay's dtoa, mode 0) takes the one with the even last digit.
Formatters that round such ties up print the other candidate (`...0625` -> `...063`).

Searches doubles m * 2**k (random odd m, random k) with a fixed seed and keeps up to 12 ties
per range: |x| < 1e-4 (scientific), 1e-4 <= |x| < 1e16 (fixed); none exist for |x| >= 1e16.
Plus widened float32 ties (common in dump output). Each line: the 16 hex digits of the
IEEE bits, a space, repr(x).

Usage: python3 scripts/gen_py_float_ties.py   (from the repository root; deterministic)
"""
import os
import random
import struct
from decimal import Decimal

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "py_float_ties.txt")


def is_tie(x):
    if x != x or x in (float("inf"), float("-inf")) or x == 0:
        return False
    digits = Decimal(x).normalize().as_tuple().digits
    shortest = repr(abs(x)).split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return len(digits) == len(shortest) + 1 and digits[-1] == 5


def main():
    rng = random.Random(7)
    found = {"small": [], "fixed": []}
    for _ in range(3_000_000):
        k = rng.randint(-60, 80)
        m = rng.getrandbits(rng.randint(1, 53)) | 1
        x = m * 2.0 ** -k
        if rng.random() < 0.5:
            x = -x
        if is_tie(x):
            cls = "small" if abs(x) < 1e-4 else "fixed"
            if abs(x) < 1e16 and len(found[cls]) < 12:
                found[cls].append(x)
        if all(len(v) >= 12 for v in found.values()):
            break
    f32 = []
    while len(f32) < 12:
        x = struct.unpack("<f", struct.pack("<I", rng.getrandbits(32)))[0]
        if is_tie(x):
            f32.append(x)
    vals = [3.52060699462890625, -9.4643096923828125] + found["small"] + found["fixed"] + f32
    assert all(is_tie(x) for x in vals)
    with open(OUT, "w", newline="\n") as f:
        for v in vals:
            f.write(f"{struct.unpack('<Q', struct.pack('<d', v))[0]:016x} {v!r}\n")
    print(f"wrote {len(vals)} ties to {os.path.normpath(OUT)}")


if __name__ == "__main__":
    main()
