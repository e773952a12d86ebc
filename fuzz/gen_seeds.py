#!/usr/bin/env python3
"""Write the small seed corpora of the fuzz targets into fuzz/corpus/<target>/.

Run from anywhere: `python3 fuzz/gen_seeds.py`. Deterministic (fixed random seed); the seeds
are taken from the project's own files (tests/data/logs/*, dbc/*.dbc, config/*.toml,
tests/data/logs/robot_5ms.joint2.csv) or built in each target's input format (see the doc comment
at the top of fuzz/fuzz_targets/<target>.rs).
"""
import pathlib
import random
import struct

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"
rng = random.Random(13)


def put(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def lines(path, n):
    return b"".join((ROOT / path).read_bytes().splitlines(keepends=True)[:n])


# candump: first byte 0 = no read-size steps, then log text; one seed with steps.
put("candump", "robot_5ms", b"\x00" + lines("tests/data/logs/robot_5ms.log", 20))
put("candump", "odd", b"\x00" + (ROOT / "tests/data/logs/odd.log").read_bytes())
put("candump", "raw_kinds", b"\x00" + lines("tests/data/logs/raw_kinds.log", 20))
put("candump", "steps", b"\x03\x00\x05\x01" + lines("tests/data/logs/robot_5ms.log", 12))

# asc, trc: the vendor log fixtures as they are; blf: first byte 0 = no read-size steps, then
# the file, and one seed with steps.
V = "tests/data/logs/vendor/"
put("asc", "frames", (ROOT / V / "frames.asc").read_bytes())
put("asc", "canoe", (ROOT / V / "canoe.asc").read_bytes())
for name in ["frames_v10", "frames_v11", "frames_v13", "frames_v21", "fd_v21"]:
    put("trc", name, (ROOT / V / f"{name}.trc").read_bytes())
put("blf", "frames", b"\x00" + (ROOT / V / "frames.blf").read_bytes())
put("blf", "hand", b"\x00" + (ROOT / V / "hand.blf").read_bytes())
put("blf", "steps", b"\x03\x00\x05\x01" + (ROOT / V / "hand.blf").read_bytes())

# dbc_load: small DBC files, each the header of one of the project's DBC files with one of its
# messages and that message's statements (comments, attributes, value tables, value types,
# extended multiplexing), and the files that are small enough as they are: at most
# DBC_MAX_LEN bytes, the -max_len scripts/fuzz gives the target.
DBC_MAX_LEN = 4096


def dbc_statements(text):
    """The statements after the message blocks, each ending with ';' (a CM_ may span lines)."""
    out, cur = [], []
    for line in text.splitlines(keepends=True):
        if not cur and not line.strip():
            continue
        cur.append(line)
        if line.rstrip().endswith(";"):
            out.append("".join(cur))
            cur = []
    return out


def dbc_messages(text):
    """(header, [(id, block)], statements) of a DBC text."""
    start = text.index("\nBO_ ") + 1
    header, rest = text[:start], text[start:]
    blocks, tail = [], []
    for chunk in rest.split("\n\n"):
        if chunk.startswith("BO_ "):
            blocks.append((int(chunk.split()[1]), chunk.rstrip("\n") + "\n\n"))
        else:
            tail.append(chunk)
    return header, blocks, dbc_statements("\n\n".join(tail))


def of_message(stmt, mid):
    words = stmt.split()
    if words[0] in ("BA_DEF_", "BA_DEF_DEF_", "VAL_TABLE_"):
        return True
    return str(mid) in words[:5] and any(k in words[:4] for k in ("BO_", "SG_", "VAL_", "SIG_VALTYPE_", "SG_MUL_VAL_"))


for p in ["dbc/sensors.dbc", "dbc/gateway.dbc", "dbc/truth.dbc",
          "tests/data/dbc/exotic.dbc", "tests/data/dbc/overloaded.dbc"]:
    data = (ROOT / p).read_bytes()
    stem = pathlib.Path(p).stem
    if len(data) <= DBC_MAX_LEN:
        put("dbc_load", pathlib.Path(p).name, data)
    header, blocks, stmts = dbc_messages(data.decode("cp1252"))
    for mid, block in blocks:
        text = header + block + "".join(x for x in stmts if of_message(x, mid))
        seed = text.encode("cp1252")
        if len(seed) <= DBC_MAX_LEN:
            put("dbc_load", f"{stem}.{mid}.dbc", seed)

# report_input: candump log text (the report reads candump logs).
put("report_input", "robot_5ms", lines("tests/data/logs/robot_5ms.log", 40))
put("report_input", "raw_kinds", lines("tests/data/logs/raw_kinds.log", 40))

# config: the shipped configs.
for p in sorted((ROOT / "config").glob("*.toml")):
    put("config", p.name, p.read_bytes())

# gateway: records [op, sel, t0, t1, t2, t3, payload of the message's length].
# sel 0..=8 are the sensor messages (sensors.dbc order: 6 encoders of 5 bytes, 3
# accelerometers of 8), 9 AssistEnable (2 bytes); op & 8 valid, op & 16 next sample.
SENSOR_LEN = [5] * 6 + [8] * 3


def record(op, sel, dt, payload):
    return bytes([op, sel]) + struct.pack("<I", dt) + payload


def samples(n, spacing_us=20, start_op=0):
    out = b""
    for k in range(n):
        for i, ln in enumerate(SENSOR_LEN):
            op = 8 | (16 if i == 0 else 0) | start_op
            dt = 1000 - spacing_us * 8 if i == 0 else spacing_us
            out += record(op, i, dt, bytes(rng.randrange(256) for _ in range(ln)))
    return out


put("gateway", "clean", samples(12))
put("gateway", "enable", record(8, 9, 5, b"\x01\x00") + samples(8))
# A forward jump of 3600 s (op 3: ms) and a step back of 5 ms (op 4: µs) in the middle.
put("gateway", "jumps", samples(5) + record(3 | 8, 0, 3_600_000, b"\x00" * 5)
    + samples(4) + record(4 | 8, 1, 5000, b"\x00" * 5) + samples(4))
put("gateway", "garbage", samples(3) + bytes(rng.randrange(256) for _ in range(200)))

# dump_render: [flags, ...]. flags 16 = the builtin catalogue, then frame records
# [kind, len, dt, data…]; otherwise [nsig, len, 8 bytes per signal] first.
def frame_records(n):
    out = b""
    for _ in range(n):
        kind = rng.randrange(256)
        ln = rng.randrange(256)
        n_data = 64 if kind & 7 == 3 else 8
        out += bytes([kind, ln, rng.randrange(256)]) + bytes(rng.randrange(256) for _ in range(n_data))
    return out


put("dump_render", "builtin", bytes([16]) + frame_records(30))
put("dump_render", "builtin_csv", bytes([16 | 2 | 4]) + frame_records(30))
# Three signals: Intel 12-bit at 0, Motorola signed 8-bit at 23, float32 at 32.
sigs = bytes([0, 0, 11, 0, 0, 0, 0x21, 1]) + bytes([23, 0, 7, 1, 3, 0, 0x4A, 0]) \
    + bytes([32, 0, 0, 6, 2, 0, 0x60, 0])
put("dump_render", "generated", bytes([0, 2, 8]) + sigs + frame_records(20))
put("dump_render", "generated_raw_csv", bytes([1 | 2, 2, 8]) + sigs + frame_records(20))

# filter_csv: [order, cutoff/2 Hz, flags, text]; flags 1 zero-phase, 2 columns on a '#' line.
def numeric_csv(rows, cols):
    head = b"time," + b",".join(b"c%d" % c for c in range(cols)) + b"\n"
    return head + b"".join(
        b"%.6f," % (i / 1000) + b",".join(b"%r" % rng.uniform(-1e3, 1e3) for _ in range(cols)) + b"\n"
        for i in range(rows))


# A dump --csv output (empty fields until a signal's first frame: an error when filtered).
put("filter_csv", "dump_csv", bytes([4, 25, 0]) + (ROOT / "tests/data/logs/robot_5ms.joint2.csv").read_bytes())
put("filter_csv", "causal", bytes([4, 25, 0]) + numeric_csv(30, 3))
put("filter_csv", "zero_phase", bytes([2, 50, 1]) + numeric_csv(40, 2))
put("filter_csv", "columns", bytes([4, 100, 2]) + b"#c1, c0\n" + numeric_csv(20, 3).replace(b"\n", b"\r\n", 3))

# signal_roundtrip: records of 17 random bytes.
for i in range(4):
    put("signal_roundtrip", f"random{i}", bytes(rng.randrange(256) for _ in range(17 * 40)))
