#!/usr/bin/env python3
"""Generate the cantools reference fixtures for the Rust DBC codec tests (tests/integration/dbc_cantools.rs).

For every message of every DBC in dbc/ and of tests/data/dbc/exotic.dbc:
  * decode cases: seeded random payloads (plus payloads built from random physical values,
    wrong-length and over-length payloads) -> cantools `decode_simple(decode_choices=False,
    scaling=True)` values, and the text `cantools decode --single-line` prints after `::`
    (with and without `-c`, i.e. choices decoded or not);
  * encode cases: physical values (random in range, rounding ties, out of range, NaN) ->
    cantools `encode(strict=True, scaling=True)` bytes or the exception it raises.
It also loads every DBC with cantools in strict mode (fails loudly if one does not load) and
runs the real `cantools decode -s` command line on a candump log of random frames of the
project's DBC files, recording its output lines verbatim.

Output (tab-separated, one case per line, '#' comments):
  tests/data/dbc/cantools_decode.tsv  file, message, id, hex, values, line, line_raw
      values: ';'-joined name=T:V with T = i (Python int) or f (float repr); 'ERR' if
      cantools refused (the message in the line columns)
  tests/data/dbc/cantools_encode.tsv  file, message, values, bad_signal, result
      result: hex bytes, or ERR:<ExceptionClass>
  tests/data/dbc/cantools_cli.txt     candump line and cantools' output line, alternating
      (input file: first line "# dbc <path>")
  tests/data/dbc/raw_kinds.dbc        one message per signal kind: signed and unsigned integers
      of 1 to 64 bits in both byte orders, float32 and float64 in both byte orders
  tests/data/logs/raw_kinds.log       candump log of seeded random, all-zero and all-one frames
      of those messages
  tests/data/logs/raw_kinds.tsv       per log line: message and signal, and the raw value
      cantools `decode_simple(decode_choices=False, scaling=False)` returns (i:int / f:repr)

The DBC corpus, tests/data/dbc/corpus/ (the table and the differences: docs/dbc.md):
  cantools/*.dbc       cantools' own test set (MIT, see cantools/LICENSE), the files of the
                       PyPI sdist that cantools loads in strict mode (`--import-cantools-tests`
                       copies them again)
  min_*.dbc            one minimal case per behaviour of cantools that `dump` matches
  wild/*.dbc           hand-written files modelled on features of public DBC files (CRLF and
                       cp1252, CAN FD sized by length only, J1939 with long names, multiplexing
                       variants)
  <name>.log           per DBC: a candump log of seeded random frames of each message
                       (multiplexors on a page most of the time, every value of small ones),
                       all-zero and all-one payloads, one shorter and one longer; an unknown id
  <name>.cantools.txt  what `cantools decode --single-line <name>.dbc < <name>.log` prints
  <name>.extended.tsv  for frames of extended ids up to 0x7FF, which cantools 45.1's `decode`
                       looks up as standard ids: what the same loop prints with the id looked
                       up as extended (log line number, line)
`--corpus` writes the logs and cantools' output, then compares `hodo-gateway dump` with it line
by line and prints the table (exit 1 on an undocumented difference; `--compare-corpus` only
compares, `--corpus-cantools` only generates; $HODO_GATEWAY names the binary, else
target/debug/hodo-gateway is built). tests/integration/dbc_cantools.rs asserts the same.

`--raw-kinds` writes only the raw-kinds files.

Usage: python3 scripts/gen_cantools_fixtures.py   (from the repository root; installs
cantools 45.1.0 with pip if it is missing or another version). Deterministic: seeded with SEED,
RAW_SEED and CORPUS_SEED below.
"""

import importlib
import os
import re
import random
import subprocess
import sys
import zlib

SEED = 20261214
N_RANDOM = 24  # random-payload decode cases per message
N_VALUES = 8  # physical-value encode cases per message (or multiplexer page)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "data", "dbc")


CANTOOLS_VERSION = "45.1.0"


def ensure_cantools():
    """cantools at exactly CANTOOLS_VERSION (installed with pip when missing or another version)."""
    try:
        from importlib.metadata import version

        if version("cantools") == CANTOOLS_VERSION:
            return importlib.import_module("cantools")
    except ImportError:
        pass
    except Exception:  # importlib.metadata.PackageNotFoundError
        pass
    subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", f"cantools=={CANTOOLS_VERSION}"])
    return importlib.import_module("cantools")


cantools = ensure_cantools()
from cantools import logreader  # noqa: E402
from cantools.subparsers.__utils__ import format_message, format_message_by_frame_id  # noqa: E402


def dbc_files():
    files = sorted(os.path.join("dbc", f) for f in os.listdir(os.path.join(ROOT, "dbc")) if f.endswith(".dbc"))
    files.append(os.path.join("tests", "data", "dbc", "exotic.dbc"))
    return files


def tv(v):
    """Typed value: i:int or f:repr(float)."""
    if isinstance(v, bool):
        v = int(v)
    if isinstance(v, int):
        return f"i:{v}"
    return f"f:{v!r}"


def fmt_line(msg, data, decode_choices):
    """What `cantools decode -s` prints after '::' (strict: exact length required)."""
    try:
        decoded = msg.decode_simple(data, decode_choices, allow_truncated=False, allow_excess=False)
        return format_message(msg, decoded, True)
    except cantools.database.errors.DecodeError as e:
        return f" {e}"


def mux_signal(msg):
    for s in msg.signals:
        if s.is_multiplexer:
            return s
    return None


def mux_pages(msg):
    sw = mux_signal(msg)
    if sw is None:
        return None, [None]
    ids = sorted({i for s in msg.signals for i in (s.multiplexer_ids or [])})
    return sw, ids


def raw_range(sig):
    if sig.is_float:
        return None
    if sig.is_signed:
        return -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    return 0, (1 << sig.length) - 1


def phys_range(sig):
    """(lo, hi) physical range to draw values from."""
    if sig.minimum is not None and sig.maximum is not None and sig.minimum < sig.maximum:
        return float(sig.minimum), float(sig.maximum)
    if sig.is_float:
        return -1e6, 1e6
    lo, hi = raw_range(sig)
    a, b = lo * sig.scale + sig.offset, hi * sig.scale + sig.offset
    return min(a, b), max(a, b)


def random_value(rng, sig, tie=False):
    lo, hi = phys_range(sig)
    if sig.is_float:
        return rng.uniform(lo, hi) if rng.random() < 0.8 else rng.choice([0.0, -0.0, 1.5, -2.25, 1e-7])
    rlo, rhi = raw_range(sig)
    # raw values whose physical image is inside [lo, hi]
    cands = [r for r in (rlo, rhi) if lo - 1e-9 <= r * sig.scale + sig.offset <= hi + 1e-9]
    raw = rng.randint(rlo, rhi)
    v = raw * sig.scale + sig.offset
    if not (lo <= v <= hi):
        raw = rng.choice(cands) if cands else 0
    v = raw * sig.scale + sig.offset
    if tie and raw < rhi:
        # exactly half-way between two raw values (in exact arithmetic)
        t = (raw + 0.5) * sig.scale + sig.offset
        if lo <= t <= hi:
            return t
    if rng.random() < 0.3:
        # a value a little off the raw grid: rounding to nearest
        t = (raw + rng.uniform(-0.49, 0.49)) * sig.scale + sig.offset
        if lo <= t <= hi:
            return t
    return float(v) if rng.random() < 0.5 else (int(v) if float(v).is_integer() else v)


def page_signals(msg, sw, page):
    out = []
    for s in msg.signals:
        if s.multiplexer_ids is None or page in s.multiplexer_ids:
            out.append(s)
    return out


def main():
    rng = random.Random(SEED)
    dec_rows = []
    enc_rows = []
    for path in dbc_files():
        db = cantools.database.load_file(os.path.join(ROOT, path), strict=True)
        for msg in db.messages:
            sw, pages = mux_pages(msg)
            payloads = []
            for k in range(N_RANDOM):
                data = bytearray(rng.getrandbits(8) for _ in range(msg.length))
                if sw is not None and k % 5 != 4:
                    # a valid page most of the time, an unknown page value sometimes
                    start = sw.start
                    page = pages[k % len(pages)]
                    word = int.from_bytes(data, "little")
                    mask = ((1 << sw.length) - 1) << start
                    word = (word & ~mask) | (page << start)
                    data = bytearray(word.to_bytes(msg.length, "little"))
                payloads.append(bytes(data))
            # payloads built from physical values
            for page in pages:
                sigs = page_signals(msg, sw, page)
                vals = {s.name: random_value(rng, s) for s in sigs}
                if sw is not None:
                    vals[sw.name] = page
                payloads.append(msg.encode(vals, strict=False))
            payloads.append(bytes(msg.length))
            payloads.append(b"\xff" * msg.length)
            for data in payloads:
                try:
                    values = msg.decode_simple(data, decode_choices=False, scaling=True, allow_truncated=False, allow_excess=False)
                    vstr = ";".join(f"{n}={tv(v)}" for n, v in values.items())
                except cantools.database.errors.DecodeError:
                    vstr = "ERR"
                dec_rows.append((path, msg.name, data.hex(), vstr, fmt_line(msg, data, True), fmt_line(msg, data, False)))
            # over-length (cantools CLI says wrong size; decode with allow_excess gives values)
            # one length up that a real frame can have (classic <= 8, FD: the next FD length)
            fd_lengths = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]
            longer = [n for n in fd_lengths if n > msg.length and (msg.is_fd or n <= 8)]
            long = payloads[0] + bytes([0x5A] * ((longer[0] if longer else msg.length) - msg.length))
            try:
                values = msg.decode_simple(long, decode_choices=False, scaling=True, allow_truncated=False, allow_excess=True)
                vstr = "LONG:" + ";".join(f"{n}={tv(v)}" for n, v in values.items())
            except cantools.database.errors.DecodeError:
                vstr = "LONG:ERR"
            if longer:
                dec_rows.append((path, msg.name, long.hex(), vstr, fmt_line(msg, long, True), fmt_line(msg, long, False)))
            if msg.length > 0:
                shorter = [n for n in fd_lengths if n < msg.length]
                short = payloads[0][: shorter[-1]]
                dec_rows.append((path, msg.name, short.hex(), "SHORT", fmt_line(msg, short, True), fmt_line(msg, short, False)))

            # encode cases, per page
            for page in pages:
                sigs = page_signals(msg, sw, page)
                for k in range(N_VALUES):
                    vals = {}
                    for s in sigs:
                        vals[s.name] = random_value(rng, s, tie=(k % 3 == 1))
                    if sw is not None:
                        vals[sw.name] = page
                    enc_rows.append(encode_row(path, msg, vals, ""))
                # out of range / special values, one bad signal at a time
                for s in sigs:
                    if s is sw:
                        continue
                    for bad in bad_values(s):
                        vals = {t.name: random_value(rng, t) for t in sigs}
                        if sw is not None:
                            vals[sw.name] = page
                        vals[s.name] = bad
                        enc_rows.append(encode_row(path, msg, vals, s.name))

    with open(os.path.join(OUT, "cantools_decode.tsv"), "w") as f:
        f.write(f"# generated by scripts/gen_cantools_fixtures.py (cantools {cantools.__version__}, seed {SEED})\n")
        f.write("# file\tmessage\thex\tvalues\tline\tline_raw\n")
        for r in dec_rows:
            f.write("\t".join(r) + "\n")
    with open(os.path.join(OUT, "cantools_encode.tsv"), "w") as f:
        f.write(f"# generated by scripts/gen_cantools_fixtures.py (cantools {cantools.__version__}, seed {SEED})\n")
        f.write("# file\tmessage\tvalues\tbad_signal\tresult\n")
        for r in enc_rows:
            f.write("\t".join(r) + "\n")
    cli_cases(rng)
    print(f"{len(dec_rows)} decode cases, {len(enc_rows)} encode cases")


def bad_values(s):
    out = []
    lo, hi = phys_range(s)
    tol = abs(s.scale) * 1e-6
    if s.is_float:
        if s.minimum is not None and s.maximum is not None and s.minimum < s.maximum:
            out += [hi + abs(hi) * 1e-3 + 1.0, lo - abs(lo) * 1e-3 - 1.0, float("inf")]
        return out
    out += [hi + 2 * abs(s.scale), lo - 2 * abs(s.scale)]
    # just inside cantools' tolerance: accepted and rounded
    out += [hi + tol / 2, lo - tol / 2]
    out.append(float("nan"))
    rlo, rhi = raw_range(s)
    if s.minimum is None or s.maximum is None or not (s.minimum < s.maximum):
        out.append((rhi + 1) * s.scale + s.offset)
    if s.choices:
        for raw in s.choices:
            out.append(raw * s.scale + s.offset)
    return out


def encode_row(path, msg, vals, bad):
    vstr = ";".join(f"{n}={tv(v)}" for n, v in vals.items())
    try:
        res = msg.encode(vals, scaling=True, strict=True).hex()
    except Exception as e:  # EncodeError, OverflowError, ValueError, bitstruct.Error
        res = f"ERR:{type(e).__name__}"
    return (path, msg.name, vstr, bad, res)


def cli_cases(rng):
    """Run the real `cantools decode -s` on candump logs of the project DBC files."""
    out = []
    for path in sorted(os.path.join("dbc", f) for f in os.listdir(os.path.join(ROOT, "dbc")) if f.endswith(".dbc")):
        db = cantools.database.load_file(os.path.join(ROOT, path))
        lines = []
        for msg in db.messages:
            for _ in range(3):
                data = bytes(rng.getrandbits(8) for _ in range(msg.length))
                ident = f"{msg.frame_id:08X}" if msg.is_extended_frame else f"{msg.frame_id:03X}"
                if msg.is_fd:
                    lines.append(f"(1.000000) can0 {ident}##1{data.hex().upper()}")
                else:
                    lines.append(f"(1.000000) can0 {ident}#{data.hex().upper()}")
        # an unknown id and a wrong length
        lines.append("(1.000000) can0 7AB#0102")
        msg = db.messages[0]
        ident = f"{msg.frame_id:08X}" if msg.is_extended_frame else f"{msg.frame_id:03X}"
        sep = "##1" if msg.is_fd else "#"
        lines.append(f"(1.000000) can0 {ident}{sep}01")
        res = subprocess.run(
            [sys.executable, "-m", "cantools", "decode", "-s", os.path.join(ROOT, path)],
            input="\n".join(lines) + "\n",
            capture_output=True,
            text=True,
            check=True,
        )
        got = res.stdout.splitlines()
        if len(got) != len(lines):
            raise SystemExit(f"cantools decode printed {len(got)} lines for {len(lines)}")
        out.append(f"# dbc {path}")
        for a, b in zip(lines, got):
            out.append(a)
            out.append(b)
    with open(os.path.join(OUT, "cantools_cli.txt"), "w") as f:
        f.write(f"# generated by scripts/gen_cantools_fixtures.py (cantools {cantools.__version__}): input line, then output line of `cantools decode -s`\n")
        f.write("\n".join(out) + "\n")


RAW_SEED = 20261217


def raw_kinds():
    """The raw-value fixtures: every integer width, signedness and byte order, and floats."""
    rng = random.Random(RAW_SEED)
    kinds = []
    for order in ("intel", "motorola"):
        for signed in (False, True):
            for size in range(1, 65):
                kinds.append((order, signed, size, None))
        for fl in (32, 64):
            kinds.append((order, True, fl, fl))
    lines = ['VERSION "raw-kinds-1"', "", "NS_ :", "\tSIG_VALTYPE_", "", "BS_:", "", "BU_: Tester", ""]
    valtypes = []
    for n, (order, signed, size, fl) in enumerate(kinds):
        mid = 0x100 + n
        kind = f"F{fl}" if fl else ("S" if signed else "U") + str(size)
        name = f"Raw_{'I' if order == 'intel' else 'M'}{kind}"
        # a random position that fits in 8 bytes (big-endian: the MSB position in the
        # sawtooth numbering of DBC)
        pos = rng.randint(0, 64 - size)
        if order == "intel":
            start, o = pos, 1
        else:
            start, o = (pos // 8) * 8 + 7 - pos % 8, 0
        lines.append(f"BO_ {mid} {name}: 8 Tester")
        lines.append(f' SG_ V : {start}|{size}@{o}{"-" if signed else "+"} (1,0) [0|0] "" Tester')
        lines.append("")
        if fl:
            valtypes.append(f"SIG_VALTYPE_ {mid} V : {1 if fl == 32 else 2};")
    lines += valtypes
    dbc_path = os.path.join(OUT, "raw_kinds.dbc")
    with open(dbc_path, "w") as f:
        f.write("\n".join(lines) + "\n")
    db = cantools.database.load_file(dbc_path, strict=True)
    log, want = [], []
    t_us = 1765900000 * 1000000
    for msg in db.messages:
        payloads = [bytes(rng.getrandbits(8) for _ in range(8)) for _ in range(5)]
        payloads += [bytes(8), b"\xff" * 8, b"\x80" + bytes(7), bytes(7) + b"\x80", b"\x7f" + b"\xff" * 7]
        for data in payloads:
            t_us += 1000
            log.append(f"({t_us // 1000000}.{t_us % 1000000:06d}) can0 {msg.frame_id:03X}#{data.hex().upper()}")
            values = msg.decode_simple(data, decode_choices=False, scaling=False, allow_truncated=False, allow_excess=False)
            want.append("\t".join([msg.name, ";".join(f"{k}={tv(v)}" for k, v in values.items())]))
    logs = os.path.join(ROOT, "tests", "data", "logs")
    with open(os.path.join(logs, "raw_kinds.log"), "w") as f:
        f.write("\n".join(log) + "\n")
    with open(os.path.join(logs, "raw_kinds.tsv"), "w") as f:
        f.write(f"# generated by scripts/gen_cantools_fixtures.py (cantools {cantools.__version__}, seed {RAW_SEED})\n")
        f.write("# message\tvalues (one row per line of raw_kinds.log)\n")
        f.write("\n".join(want) + "\n")
    print(f"{len(kinds)} raw kinds, {len(log)} frames")


CORPUS_SEED = 20261225
CORPUS = os.path.join(OUT, "corpus")
N_CORPUS = 16  # random payloads per message (more for small multiplexors: every value)
FD_LENGTHS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64]


def corpus_files():
    out = []
    for d, _, names in sorted(os.walk(CORPUS)):
        out += [os.path.join(d, n) for n in sorted(names) if n.lower().endswith(".dbc")]
    return sorted(out)


def set_field(data, length, sig, raw):
    """Write `raw` (two's complement for negative values) into the signal's bits of `data`."""
    n = sig.length
    raw &= (1 << n) - 1
    if sig.byte_order == "little_endian":
        w = int.from_bytes(data, "little")
        w = (w & ~(((1 << n) - 1) << sig.start)) | (raw << sig.start)
        return bytearray(w.to_bytes(length, "little"))
    msb = 8 * (sig.start // 8) + 7 - sig.start % 8  # network bit number of the MSB
    shift = 8 * length - msb - n
    w = int.from_bytes(data, "big")
    w = (w & ~(((1 << n) - 1) << shift)) | (raw << shift)
    return bytearray(w.to_bytes(length, "big"))


def mux_ids(msg, sig):
    """The multiplexer numbers that select a page of `sig` in cantools' codec."""
    ids = {i for s in msg.signals if s.multiplexer_signal == sig.name for i in (s.multiplexer_ids or [])}
    return ids | set((sig.choices or {}).keys())


def mux_raws(sig, ids):
    """Raw field values whose cantools multiplexer number (with or without value tables) is a page."""
    if not ids:
        return []
    if sig.length <= 10 and not sig.is_float:
        out = []
        for bits in range(1 << sig.length):
            raw = bits - (1 << sig.length) if sig.is_signed and bits >> (sig.length - 1) else bits
            nums = {int(sig.conversion.raw_to_scaled(raw, False))}
            choice = (sig.choices or {}).get(raw)
            if choice is not None:
                nums.add(sig.conversion.choice_to_number(str(choice)))
            if nums & ids:
                out.append(raw)
        return out
    return [round((i - sig.offset) / sig.scale) for i in sorted(ids)]


def corpus_frames(db, rng, t0):
    """candump lines for every message of `db`: random payloads (multiplexors on a page most of
    the time; every value of multiplexors of up to 4 bits), all-zero and all-one payloads, a
    payload one length shorter and one longer; then an unknown id."""
    lines = []
    t = t0
    for msg in db.messages:
        if msg.length > 64:
            continue  # no CAN frame is that long
        ident = f"{msg.frame_id:08X}" if msg.is_extended_frame else f"{msg.frame_id:03X}"
        fd = msg.is_fd or msg.length > 8
        muxes = [s for s in msg.signals if s.is_multiplexer]
        pages = {s.name: mux_raws(s, mux_ids(msg, s)) for s in muxes}
        payloads = []
        small = [s for s in muxes if s.length <= 4]
        combos = [[]]
        for s in small:
            combos = [c + [(s, v)] for c in combos for v in range(1 << s.length)]
        if len(combos) > 256:
            combos = [[]]
        for k in range(N_CORPUS + (len(combos) if combos != [[]] else 0)):
            data = bytearray(rng.getrandbits(8) for _ in range(msg.length))
            for s in msg.signals:
                # value-table entries half of the time (named values), multiplexors on a page
                if s.choices and not s.is_multiplexer and not s.is_float and rng.random() < 0.5:
                    data = set_field(data, msg.length, s, rng.choice(list(s.choices)))
            for s in muxes:
                if pages[s.name] and rng.random() < 0.8:
                    data = set_field(data, msg.length, s, rng.choice(pages[s.name]))
            if k >= N_CORPUS:
                for s, v in combos[k - N_CORPUS]:
                    data = set_field(data, msg.length, s, v)
            payloads.append(bytes(data))
        payloads += [bytes(msg.length), b"\xff" * msg.length]
        shorter = [n for n in FD_LENGTHS if n < msg.length and (fd or n <= 8)]
        longer = [n for n in FD_LENGTHS if n > msg.length and (fd or n <= 8)]
        if shorter:
            payloads.append(payloads[0][: shorter[-1]])
        if longer:
            payloads.append(payloads[0] + bytes([0xA5] * (longer[0] - msg.length)))
        if msg.length not in FD_LENGTHS:
            # no frame has this length (cantools accepts the message): frames of the next length
            payloads = [p + bytes(min(n for n in FD_LENGTHS if n > msg.length) - msg.length) for p in payloads[:4]]
        for data in payloads:
            t += 1000
            sep = "##1" if fd else "#"
            lines.append(f"({t // 1000000}.{t % 1000000:06d}) can0 {ident}{sep}{data.hex().upper()}")
    used = {(m.frame_id, m.is_extended_frame) for m in db.messages}
    unknown = next(i for i in range(0x7FF, 0, -1) if (i, False) not in used)
    lines.append(f"({(t + 1000) // 1000000}.{(t + 1000) % 1000000:06d}) can0 {unknown:03X}#0102")
    return lines


def corpus(compare=True):
    """The DBC corpus: for every tests/data/dbc/corpus/**/*.dbc a candump log of its messages
    (<name>.log) and what `cantools decode --single-line` prints for it (<name>.cantools.txt),
    then the comparison with `hodo-gateway dump` (`compare_corpus`)."""
    for path in corpus_files():
        db = cantools.database.load_file(path, strict=True)
        stem = path[: -len(".dbc")]
        # seeded per file, so that adding a file changes no other file's log
        name = os.path.relpath(path, CORPUS)
        key = zlib.crc32(name.encode())
        rng = random.Random(CORPUS_SEED * 2**32 + key)
        lines = corpus_frames(db, rng, 1766620800_000000 + (key % 1000) * 100_000_000)
        with open(stem + ".log", "w") as f:
            f.write("\n".join(lines) + "\n")
        res = subprocess.run(
            [sys.executable, "-m", "cantools", "decode", "--single-line", path],
            input="\n".join(lines) + "\n",
            capture_output=True,
            text=True,
            check=True,
        )
        got = res.stdout.splitlines()
        if len(got) != len(lines):
            raise SystemExit(f"{path}: cantools decode printed {len(got)} lines for {len(lines)}")
        with open(stem + ".cantools.txt", "w") as f:
            f.write(res.stdout)
        # cantools 45.1's `decode` looks an extended id up to 0x7FF up as the standard id (so
        # it never decodes these frames); what it prints when the id is looked up as extended
        # (the same loop, force_extended_id) is the reference for them.
        ext = []
        for i, line in enumerate(lines):
            if not as_standard(line):
                continue
            frame = logreader.Parser().parse(line)
            try:
                db.get_message_by_frame_id(frame.frame_id, force_extended_id=True)
            except KeyError:
                continue
            text = format_message_by_frame_id(
                db, frame.frame_id | 0x80000000, frame.data, True, True, True,
                allow_truncated=False, allow_excess=False,
            )
            ext.append(f"{i + 1}\t{line} ::{text}")
        ext_path = stem + ".extended.tsv"
        if ext:
            with open(ext_path, "w") as f:
                f.write("# line of the log, then what cantools prints for it with the id looked up as extended\n")
                f.write("\n".join(ext) + "\n")
        elif os.path.exists(ext_path):
            os.remove(ext_path)
    if compare:
        compare_corpus()


def hodo_gateway():
    """The `hodo-gateway` binary: $HODO_GATEWAY, else target/debug (built with cargo)."""
    if os.environ.get("HODO_GATEWAY"):
        return os.environ["HODO_GATEWAY"]
    subprocess.check_call(["cargo", "build", "--quiet", "--bin", "hodo-gateway"], cwd=ROOT)
    return os.path.join(ROOT, "target", "debug", "hodo-gateway")


def mojibake(line):
    """`line` as cantools prints the same text read from a UTF-8 file as cp1252."""
    return line.encode("utf-8").decode("cp1252", errors="replace")


EXTENDED_SMALL = re.compile(r"^(\(\S+\) \S+ )0{5}([0-7][0-9A-F]{2})(#.*)$")


def as_standard(log_line):
    """The candump line of an extended id up to 0x7FF written as the standard id, or None."""
    m = EXTENDED_SMALL.match(log_line)
    return m and m.group(1) + m.group(2) + m.group(3)


def compare_corpus():
    """`hodo-gateway dump` against the committed cantools output, line by line. Documented
    differences:
      * the DBC is UTF-8: cantools prints it as cp1252 mojibake, `dump` right; the line is then
        cantools' once re-read as cp1252, and `dump --dbc-encoding cp1252` prints cantools' line;
      * an extended id up to 0x7FF (`00000123#…`): cantools 45.1's `decode` looks it up as the
        standard id; its line is then what `dump` prints for the frame written as standard, and
        `dump`'s line is what cantools prints with the id looked up as extended (<name>.extended.tsv).
    Prints the corpus table of docs/dbc.md; exits 1 on any other difference."""
    exe = hodo_gateway()
    rows, bad = [], 0
    total = [0, 0, 0, 0, 0]
    for path in corpus_files():
        stem = path[: -len(".dbc")]
        want = open(stem + ".cantools.txt", encoding="utf-8").read().splitlines()

        def dump(*extra):
            r = subprocess.run(
                [exe, "dump", "--log", stem + ".log", "--dbc", path, *extra], capture_output=True, text=True
            )
            if r.returncode != 0:
                raise SystemExit(f"{path}: dump exited {r.returncode}: {r.stderr.strip()}")
            return r.stdout.splitlines()

        got = dump()
        exact = dump("--dbc-encoding", "cp1252")
        log = open(stem + ".log").read().splitlines()
        std = {}
        pending = [i for i, line in enumerate(log) if as_standard(line)]
        if pending:
            r = subprocess.run(
                [exe, "dump", "--log", "-", "--dbc", path],
                input="".join(as_standard(log[i]) + "\n" for i in pending),
                capture_output=True, text=True, check=True,
            )
            for i, line in zip(pending, r.stdout.splitlines()):
                std[i] = log[i] + line[len(as_standard(log[i])):]
        ext_ref = {}
        if os.path.exists(stem + ".extended.tsv"):
            for row in open(stem + ".extended.tsv", encoding="utf-8").read().splitlines()[1:]:
                n, text = row.split("\t", 1)
                ext_ref[int(n) - 1] = text
        same = utf8 = extended = 0
        for i, w in enumerate(want):
            g = got[i] if i < len(got) else None
            if g == w:
                same += 1
            elif g is not None and mojibake(g) == w and exact[i] == w:
                utf8 += 1
            elif std.get(i) == w and ext_ref.get(i, g) == g:
                extended += 1
            else:
                bad += 1
                print(f"{os.path.relpath(path, ROOT)}:{i + 1}:\n  cantools: {w}\n  dump:     {g}", file=sys.stderr)
        if len(got) != len(want):
            bad += 1
            print(f"{path}: {len(got)} lines from dump, {len(want)} from cantools", file=sys.stderr)
        nmsg = len(cantools.database.load_file(path).messages)
        row = (nmsg, len(want), same, utf8, extended)
        rows.append((os.path.relpath(path, CORPUS),) + row)
        for k, v in enumerate(row):
            total[k] += v
    print("| File | Messages | Frames | Identical lines | Documented: UTF-8 DBC | Documented: extended id ≤ 0x7FF |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print("| `" + r[0] + "` | " + " | ".join(str(v) for v in r[1:]) + " |")
    print(f"| **{len(rows)} files** | " + " | ".join(f"**{v}**" for v in total) + " |")
    if bad:
        raise SystemExit(f"{bad} lines differ from cantools without a documented reason")


def import_cantools_tests():
    """Copy the DBC files of cantools' own test set (the MIT-licensed PyPI sdist of
    CANTOOLS_VERSION) that cantools loads in strict mode into tests/data/dbc/corpus/cantools/."""
    import glob
    import shutil
    import tarfile
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        subprocess.check_call(
            [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--no-binary", ":all:",
             f"cantools=={CANTOOLS_VERSION}", "-d", tmp]
        )
        (sdist,) = glob.glob(os.path.join(tmp, "cantools-*.tar.gz"))
        with tarfile.open(sdist) as tar:
            tar.extractall(tmp, filter="data")
        src = os.path.join(tmp, f"cantools-{CANTOOLS_VERSION}")
        dst = os.path.join(CORPUS, "cantools")
        os.makedirs(dst, exist_ok=True)
        shutil.copy(os.path.join(src, "LICENSE"), os.path.join(dst, "LICENSE"))
        kept = 0
        for f in sorted(glob.glob(os.path.join(src, "tests", "files", "dbc", "*"))):
            if not f.lower().endswith(".dbc"):
                continue
            try:
                cantools.database.load_file(f, strict=True)
            except Exception as e:  # cantools refuses it: nothing to compare against
                print(f"skipped {os.path.basename(f)}: {str(e).splitlines()[0]}")
                continue
            shutil.copy(f, os.path.join(dst, os.path.basename(f)))
            kept += 1
        print(f"{kept} DBC files from cantools {CANTOOLS_VERSION}'s test set")


if __name__ == "__main__":
    if sys.argv[1:] == ["--raw-kinds"]:
        raw_kinds()
    elif sys.argv[1:] == ["--corpus"]:
        corpus()
    elif sys.argv[1:] == ["--corpus-cantools"]:
        corpus(compare=False)
    elif sys.argv[1:] == ["--compare-corpus"]:
        compare_corpus()
    elif sys.argv[1:] == ["--import-cantools-tests"]:
        import_cantools_tests()
    else:
        main()
        raw_kinds()
        corpus()
