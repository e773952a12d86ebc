#!/usr/bin/env python3
"""Generate the `hodo-gateway dump` fixtures under tests/data/logs/ with cantools.

Writes
  robot_5ms.log                 5 ms of traffic: 9 sensor frames per 1 kHz sample on can0, the
                                gateway's estimate frames on can1 (Joint*_Estimates, InteractionForce,
                                GatewayStatus, AssistEnable/AssistCommand), simulator truth frames
                                (extended ids) on can2. Encoded with cantools from dbc/*.dbc.
  robot_5ms.cantools.txt        what cantools prints for that log with all three DBC files loaded
                                (the cantools `decode` command loop, on one database holding the three
                                files: `cantools decode` itself takes only one file).
  robot_5ms.sensors.cantools.txt  `python -m cantools decode -s dbc/sensors.dbc < robot_5ms.log`
  odd.log                       the other things a real log holds: unknown ids, wrong lengths, remote
                                frames, an error frame, a raw-DLC frame, CAN FD flags 0/4/5, a 9-decimal
                                timestamp, ` R`/` T` direction suffixes.
  odd.cantools.txt              cantools' output for odd.log (all three DBC files).
  robot_5ms.csv                 the expected `dump --csv` table: one row per timestamp, one column per
                                signal (`Message.signal`), last value held, numbers as Python prints them
                                (cantools `decode_message(..., decode_choices=False)`).
  robot_5ms.joint2.csv          the same for `--filter 'Joint2*'`.

Run from the repository root: `python3 scripts/gen_dump_fixtures.py`. Installs cantools if missing.
Deterministic (seeded).
"""
import io
import math
import os
import random
import subprocess
import sys

try:
    import cantools  # noqa: F401
except ImportError:  # pragma: no cover
    subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", "cantools"])

import cantools
from cantools import logreader
from cantools.subparsers.__utils__ import format_message_by_frame_id

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "data", "logs")
DBCS = [os.path.join(ROOT, "dbc", n) for n in ("sensors.dbc", "gateway.dbc", "truth.dbc")]
T0_US = 1765686000_000000  # 2025-12-14 04:20:00 UTC, in microseconds


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def load_all():
    db = cantools.database.load_file(DBCS[0])
    for p in DBCS[1:]:
        db.add_dbc_file(p)
    return db


def line(t_us, iface, frame_id, extended, data, fd):
    ident = f"{frame_id:08X}" if extended else f"{frame_id:03X}"
    sep = "##1" if fd else "#"
    return f"({t_us // 1_000_000:010d}.{t_us % 1_000_000:06d}) {iface} {ident}{sep}{data.hex().upper()}"


def encode(db, name, values, counter=None):
    m = db.get_message_by_name(name)
    v = dict(values)
    if counter is not None:
        v["Counter"] = counter
    if "Crc" in [s.name for s in m.signals]:
        v["Crc"] = 0
        data = bytearray(m.encode(v))
        data[-1] = crc8_j1850(data[:-1])
        data = bytes(data)
    else:
        data = m.encode(v)
    return m, data


def gen_robot_log(db, rng):
    lines = []
    for k in range(5):
        t = T0_US + 1000 * k + rng.randrange(0, 20)
        ctr = (250 + k) % 256  # wraps through 255 -> 0
        q = [0.3 * math.sin(0.8 * k * 1e-3 + j) for j in range(3)]
        # Sensor frames, can0: motor/link encoders then accelerometers, a few us apart.
        for j in range(3):
            res = 1 << 19
            motor = int((q[j] * 101.0 / (2 * math.pi)) % 1.0 * res)
            link = int((q[j] / (2 * math.pi) + 0.001 * rng.random()) % 1.0 * res)
            for name, count in ((f"Joint{j+1}_MotorEncoder", motor), (f"Joint{j+1}_LinkEncoder", link)):
                warn = 1 if (j == 1 and k == 3 and "Link" in name) else 0
                m, data = encode(db, name, {"Count": count, "Error": 0, "Warning": warn}, ctr)
                lines.append(line(t, "can0", m.frame_id, m.is_extended_frame, data, True))
                t += 7
        for j in range(3):
            ax = [round(rng.uniform(-2.0, 2.0) / 0.0002) * 0.0002 for _ in range(3)]
            m, data = encode(db, f"Joint{j+1}_Accelerometer",
                             {"AxisX": ax[0], "AxisY": ax[1], "AxisZ": ax[2], "OverloadX": 0,
                              "OverloadY": 1 if (j == 2 and k == 1) else 0, "OverloadZ": 0, "SensorFault": 0}, ctr)
            lines.append(line(t, "can0", m.frame_id, m.is_extended_frame, data, True))
            t += 9
        # Truth frames, can2 (simulator only, extended ids).
        t_truth = t + 3
        for j in range(3):
            m, data = encode(db, f"Truth_Joint{j+1}",
                             {"Q": q[j], "Dq": 0.24 * math.cos(j + k * 1e-3), "Ddq": -0.19 * math.sin(j + k * 1e-3),
                              "Tau": 3.5 * (j + 1) + 0.01 * k, "TauExt": 0.25 * rng.uniform(-1, 1)}, ctr)
            lines.append(line(t_truth, "can2", m.frame_id, m.is_extended_frame, data, True))
            t_truth += 5
        m, data = encode(db, "Truth_EndEffector", {"Fx": 12.5 + k, "Fy": -3.25, "Mass": 1.5}, ctr)
        lines.append(line(t_truth, "can2", m.frame_id, m.is_extended_frame, data, True))
        # Operator panel enable (classic CAN), can1.
        m, data = encode(db, "AssistEnable", {"Enable": 1 if k >= 2 else 0}, ctr)
        lines.append(line(t + 40, "can1", m.frame_id, m.is_extended_frame, data, False))
        # Gateway outputs, can1, ~300 us after the sample.
        to = T0_US + 1000 * k + 300 + rng.randrange(0, 10)
        for j in range(3):
            valid = 0 if k == 0 else 1
            acc = [rng.gauss(0.0, 2.0) for _ in range(5)]
            if k == 0:
                acc[0] = float("nan")  # not yet valid: the gateway sends NaN
            m, data = encode(db, f"Joint{j+1}_Estimates",
                             {"HodoAccelRaw": acc[0], "HodoAccel": acc[1], "SosmlAccel": acc[2],
                              "MomentumAccel": acc[3], "AccelerometerAccel": acc[4],
                              "Torque": 3.5 * (j + 1) + rng.uniform(-0.05, 0.05), "ExtTorque": rng.uniform(-0.5, 0.5),
                              "HodoValid": valid, "SosmlValid": valid, "MomentumValid": valid,
                              "AccelerometerValid": 1, "TorqueValid": 1, "ExtTorqueValid": valid,
                              # The fused estimate: the mean of the filtered HODO and the
                              # accelerometers' (no extra random draw, so the other values stay).
                              "FusedAccel": 0.5 * (acc[1] + acc[4]), "FusedValid": valid}, ctr)
            lines.append(line(to, "can1", m.frame_id, m.is_extended_frame, data, True))
            to += 11
        m, data = encode(db, "InteractionForce",
                         {"Fx": 12.5 + k + rng.gauss(0, 0.1), "Fy": -3.25 + rng.gauss(0, 0.1),
                          "GmFx": 12.0 + k, "GmFy": -3.0, "ForceValid": 1, "GmForceValid": 1,
                          "NdobFx": 13.0 + k, "NdobFy": -2.5, "NdobForceValid": 1}, ctr)
        lines.append(line(to, "can1", m.frame_id, m.is_extended_frame, data, True))
        to += 11
        active = 1 if k >= 3 else 0
        m, data = encode(db, "AssistCommand",
                         {"Joint1Torque": 0.5 * active, "Joint2Torque": -0.25 * active, "Joint3Torque": 0.0,
                          "Active": active, "Phase": 0, "Limited": 0}, ctr)
        lines.append(line(to, "can1", m.frame_id, m.is_extended_frame, data, True))
        to += 11
        if k % 10 == 0:
            m, data = encode(db, "GatewayStatus",
                             {"CycleCounter": 1000 + k, "FaultStaleEncoder": 0, "FaultStaleAccel": 0,
                              "FaultInvalidEncoder": 0, "FaultInvalidAccel": 0, "FaultInterfaceDown": 0,
                              "FaultOverrun": 0, "FaultEstimator": 0, "AssistInhibited": 1,
                              "Joint1Valid": 1, "Joint2Valid": 1, "Joint3Valid": 1, "ForceValid": 1,
                              "AssistActive": 0, "FramesUsed": 9000, "FramesUnknownId": 0,
                              "FramesWrongLength": 0, "FramesCounterGap": 1, "FramesDuplicate": 0,
                              "FramesLate": 0, "FramesInvalidValue": 0, "FramesError": 0,
                              "WorstLatency": 412, "CyclesIncomplete": 0, "FramesRxOverflow": 0}, ctr)
            lines.append(line(to, "can1", m.frame_id, m.is_extended_frame, data, True))
    return lines


def odd_lines():
    return [
        "(1765686000.000100) can0 101##1A1B2C300FA",         # encoder, FD flags 1 (BRS)
        "(1765686000.000101) can0 102##4A1B2C300FA",         # flags 4 (FDF, newer can-utils)
        "(1765686000.000102) can0 103##5A1B2C300FA",         # flags 5 (FDF|BRS)
        "(1765686000.000103) can0 104##0A1B2C300FA",         # flags 0 (older can-utils, no BRS)
        "(1765686000.000200) can0 123#DEADBEEF",             # unknown standard id
        "(1765686000.000201) can0 1ABCDEF0#0011",            # unknown extended id
        "(1765686000.000300) can0 101##1A1B2C300",           # encoder frame one byte short
        "(1765686000.000301) can0 111##1000102030405060708090A0B",  # accelerometer, 12 bytes (too long)
        "(1765686000.000400) can0 101#R",                    # remote request
        "(1765686000.000401) can0 111#R8",                   # remote request with DLC
        "(1765686000.000500) can0 20000004#0004000000000000",  # error frame (controller problem)
        "(1765686000.000600) can1 090#0105000000000000_B",   # 8 bytes with raw DLC 11 (cantools: not parsed)
        "(1765686000.000601) can1 090#0107",                 # AssistEnable, Enable = 1
        "(1765686000.000602) can1 090#0007 R",               # candump -x received suffix
        "(1765686000.000603) can1 090#0108 T",               # candump -x transmitted suffix
        "(1765686000.000700123) can0 112##1C409A0BFF7F000EE",   # 9-decimal timestamp
        "(1765686000.000800) can0 18FF0001##5" + "00" * 24,  # unknown extended id, FD flags 5
    ]


def cantools_decode(db, text):
    """The loop of cantools' `decode` subcommand (cantools/subparsers/decode.py), single-line."""
    out = []
    parser = logreader.Parser(io.StringIO(text))
    for ln, frame in parser.iterlines(keep_unknowns=True):
        if frame is not None:
            ln += " ::"
            ln += format_message_by_frame_id(db, frame.frame_id, frame.data, True, True, True,
                                             allow_truncated=False, allow_excess=False)
        out.append(ln)
    return "\n".join(out) + "\n"


def pystr(v):
    return str(v) if isinstance(v, int) else repr(v)


def csv_table(db, text, want):
    """One row per timestamp, one column per wanted (message, signal), last value held."""
    cols = [(m.name, s.name) for m in [mm for d in DBCS for mm in cantools.database.load_file(d).messages]
            for s in m.signals if want(m.name, s.name)]
    idx = {c: i for i, c in enumerate(cols)}
    vals = [""] * len(cols)
    rows = ["time," + ",".join(f"{a}.{b}" for a, b in cols)]
    cur_t = None
    dirty = False
    for ln in text.splitlines():
        ts = ln[1:ln.index(")")]
        ident = ln.split()[2].split("#")[0]
        fid = int(ident, 16)
        try:
            m = db.get_message_by_frame_id(fid)
        except KeyError:
            continue
        if not any(want(m.name, s.name) for s in m.signals):
            continue
        if cur_t is not None and ts != cur_t and dirty:
            rows.append(cur_t + "," + ",".join(vals))
            dirty = False
        cur_t = ts
        data = bytes.fromhex(ln.split()[2].split("#", 1)[1].lstrip("#")[1:] if "##" in ln else ln.split()[2].split("#", 1)[1])
        dec = m.decode(data, decode_choices=False)
        for s in m.signals:
            if (m.name, s.name) in idx:
                vals[idx[(m.name, s.name)]] = pystr(dec[s.name])
        dirty = True
    if dirty:
        rows.append(cur_t + "," + ",".join(vals))
    return "\n".join(rows) + "\n"


def glob(pat, text):
    import fnmatch
    return fnmatch.fnmatchcase(text, pat)


def main():
    os.makedirs(OUT, exist_ok=True)
    rng = random.Random(20251214)
    db = load_all()
    robot = "\n".join(gen_robot_log(db, rng)) + "\n"
    odd = "\n".join(odd_lines()) + "\n"
    files = {
        "robot_5ms.log": robot,
        "robot_5ms.cantools.txt": cantools_decode(db, robot),
        "odd.log": odd,
        "odd.cantools.txt": cantools_decode(db, odd),
        "robot_5ms.csv": csv_table(db, robot, lambda m, s: True),
        "robot_5ms.joint2.csv": csv_table(db, robot, lambda m, s: glob("Joint2*", m) or glob("Joint2*", f"{m}.{s}")),
    }
    for name, text in files.items():
        with open(os.path.join(OUT, name), "w", newline="\n") as f:
            f.write(text)
    # Python's repr() of floats, for the float formatter of `dump`: widened f32 values (many
    # exact ties at 17 digits), random f64 bit patterns, and edge cases.
    import struct
    vals = [0.0, -0.0, 1.0, -1.5, 1e16, 1e15, 123456789012345678.0, 1e-4, 1e-5, 0.0001234, 1.5e-7,
            5e-324, 1.7976931348623157e308, 0.1, 0.2 + 0.1, 2.5, 1e22, 9.999999999999999e15,
            3.52060699462890625, float("inf"), float("-inf"), float("nan")]
    for _ in range(3000):
        vals.append(struct.unpack("<f", struct.pack("<I", rng.getrandbits(32)))[0])
        vals.append(struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0])
        vals.append(rng.gauss(0.0, 3.0))
    with open(os.path.join(OUT, "py_float_repr.txt"), "w", newline="\n") as f:
        for v in vals:
            f.write(f"{struct.unpack('<Q', struct.pack('<d', v))[0]:016x} {v!r}\n")
    # The cantools command line itself, on one DBC file.
    sensors = subprocess.run([sys.executable, "-m", "cantools", "decode", "-s", DBCS[0]], input=robot,
                             capture_output=True, text=True, check=True).stdout
    with open(os.path.join(OUT, "robot_5ms.sensors.cantools.txt"), "w", newline="\n") as f:
        f.write(sensors)
    print(f"wrote {len(files) + 1} files to {OUT}")


if __name__ == "__main__":
    main()
