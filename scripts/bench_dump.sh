#!/usr/bin/env bash
# Side-by-side throughput of `hodo-gateway dump --log` and `cantools decode --single-line` on the
# same 1,000,000-line candump log and the same DBC, in one run. Prints both times (wall and CPU)
# and the ratios, and fails (exit 1) when hodo-gateway is less than 50x faster in CPU time (user +
# sys of each process: on a shared machine wall time mostly measures the other jobs), or when the
# two outputs differ byte for byte.
#
# Usage: scripts/bench_dump.sh [LINES]     (default 1000000; run from anywhere)
# Needs: cargo, python3 (installs cantools with pip if missing). Builds the release binary.
set -euo pipefail

LINES="${1:-1000000}"
MIN_RATIO=50
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WORK="${BENCH_DIR:-$ROOT/target/bench-dump}"
mkdir -p "$WORK"
PY="${PYTHON:-python3}"

"$PY" -c 'import cantools' 2>/dev/null || "$PY" -m pip install --quiet cantools

echo "== building hodo-gateway (release)"
(cd "$ROOT" && cargo build --release --quiet --bin hodo-gateway)
BIN="$ROOT/target/release/hodo-gateway"

echo "== generating $LINES-line log and one merged DBC (sensors + gateway + truth) in $WORK"
"$PY" - "$ROOT" "$WORK" "$LINES" <<'EOF'
import os, random, struct, sys
import cantools

root, work, lines = sys.argv[1], sys.argv[2], int(sys.argv[3])
db = cantools.database.load_file(os.path.join(root, "dbc", "sensors.dbc"))
for n in ("gateway.dbc", "truth.dbc"):
    db.add_dbc_file(os.path.join(root, "dbc", n))
# cantools decode takes one DBC file: write the catalogue as one, used by both tools.
cantools.database.dump_file(db, os.path.join(work, "catalogue.dbc"))

rng = random.Random(1)
def crc8(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF

# Per 1 kHz cycle: the 9 sensor frames (can0), the gateway's 1 kHz outputs (can1) and, every
# 10th cycle, GatewayStatus: the catalogue's traffic. A pool of encoded payloads per message.
sensor = [m for m in db.messages if m.name.startswith("Joint") and ("Encoder" in m.name or "Accelerometer" in m.name)]
outputs = [db.get_message_by_name(n) for n in ("Joint1_Estimates", "Joint2_Estimates", "Joint3_Estimates", "InteractionForce")]
status = db.get_message_by_name("GatewayStatus")
def payload(m, ctr):
    v = {}
    for s in m.signals:
        if s.name == "Counter":
            v[s.name] = ctr
        elif s.name == "Crc":
            v[s.name] = 0
        elif s.is_float:
            v[s.name] = rng.gauss(0.0, 3.0)
        elif s.choices:
            v[s.name] = rng.choice(list(s.choices.keys()))
        else:
            lo, hi = s.minimum, s.maximum
            raw = rng.randint(0, (1 << min(s.length, 20)) - 1) if not s.is_signed else rng.randint(-30000, 30000)
            v[s.name] = min(max(raw * s.scale + s.offset, lo), hi)
    data = bytearray(m.encode(v, scaling=True, strict=False))
    if "Crc" in v:
        data[-1] = crc8(data[:-1])
    return data.hex().upper()
pool = {m.name: [payload(m, c % 256) for c in range(256)] for m in sensor + outputs + [status]}

def ident(m):
    return f"{m.frame_id:08X}" if m.is_extended_frame else f"{m.frame_id:03X}"

out = []
t_us = 1765686000_000000
k = 0
while len(out) < lines:
    c = k % 256
    t = t_us + 1000 * k
    for m in sensor:
        out.append(f"({t // 1000000:010d}.{t % 1000000:06d}) can0 {ident(m)}##1{pool[m.name][c]}")
        t += 7
    t = t_us + 1000 * k + 300
    for m in outputs + ([status] if k % 10 == 0 else []):
        out.append(f"({t // 1000000:010d}.{t % 1000000:06d}) can1 {ident(m)}##1{pool[m.name][c]}")
        t += 11
    k += 1
with open(os.path.join(work, "bench.log"), "w") as f:
    f.write("\n".join(out[:lines]) + "\n")
EOF
LOG="$WORK/bench.log"
DBC="$WORK/catalogue.dbc"
echo "   $(wc -l < "$LOG") lines, $(du -h "$LOG" | cut -f1)"

echo "== timing: hodo-gateway dump --log (release), then python -m cantools decode --single-line"
"$PY" - "$BIN" "$PY" "$DBC" "$LOG" "$WORK" "$LINES" "$MIN_RATIO" <<'EOF'
import filecmp, os, resource, subprocess, sys, time
bin_, py, dbc, log, work, lines, min_ratio = sys.argv[1:8]
lines, min_ratio = int(lines), float(min_ratio)

def run(cmd, stdin, out):
    """Wall time and CPU time (user + sys of the child) of one command."""
    # The previous run's output (~264 MB) is deleted before the clock starts: truncating it
    # in `open(out, "wb")` would be counted in the wall time.
    if os.path.exists(out):
        os.remove(out)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(out, "wb") as o, (open(stdin, "rb") if stdin else open(os.devnull, "rb")) as i:
        subprocess.run(cmd, stdin=i, stdout=o, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu

hodo_out, cant_out = os.path.join(work, "hodo.txt"), os.path.join(work, "cantools.txt")
hw, hc = run([bin_, "dump", "--dbc", dbc, "--log", log], None, hodo_out)
cw, cc = run([py, "-m", "cantools", "decode", "--single-line", dbc], log, cant_out)
same = filecmp.cmp(hodo_out, cant_out, shallow=False)
load = os.getloadavg()[0]
print("                     wall time                  CPU time (user+sys)")
print(f"hodo-gateway dump : {hw:8.3f} s {lines / hw / 1e6:7.2f} M lines/s   {hc:8.3f} s {lines / hc / 1e6:7.2f} M lines/s")
print(f"cantools decode -s: {cw:8.3f} s {lines / cw / 1e3:7.1f} k lines/s   {cc:8.3f} s {lines / cc / 1e3:7.1f} k lines/s")
print(f"ratio             : {cw / hw:8.1f} x                     {cc / hc:8.1f} x   (required >= {min_ratio:g} x in CPU time)")
print(f"outputs identical : {'yes' if same else 'NO'}   (load average {load:.1f} on {os.cpu_count()} CPUs)")
if not same:
    sys.exit(f"FAIL: outputs differ (diff {hodo_out} {cant_out})")
if cc / hc < min_ratio:
    sys.exit(f"FAIL: CPU-time ratio {cc / hc:.1f} < {min_ratio:g}")
EOF
