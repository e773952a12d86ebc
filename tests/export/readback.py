"""Read `hodo-gateway export` files back with the lab's own tools (tests/integration/cli_export.rs runs it).

  readback.py check-imports
      exit 0 when mcap, pyarrow and duckdb are importable at the versions of requirements.txt
      beside this file; else exit 2 with how to install them.
  readback.py mcap OUT.mcap LOG
      the MCAP file read with the `mcap` package: one channel per message; each channel's
      messages are, in order, exactly the frames of its id in the candump LOG (time, id, data);
      every message has the keys and value types its JSON Schema gives; prints a JSON summary.
  readback.py parquet OUT.parquet OUT.csv
      the Parquet file read with pyarrow and with DuckDB: the column types, the units in the
      file's key-value metadata, and every row from the CSV export's first on equal to it
      (`dump --csv --period`), the rows before it with a null each; prints a JSON summary.
  readback.py unfiltered OUT.parquet
      the Parquet export of a log without --filter: the columns of messages that never came
      are all null, every other column null only before its message's first frame; prints a
      JSON summary (the messages that never came, each column's leading null rows).
  readback.py fleet DOC.md DIR
      runs the first ```sql block of DOC.md with DuckDB in DIR and prints its rows as JSON
      beside the same numbers computed with pyarrow and numpy from DIR's Parquet files.
"""

import json
import math
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def pins():
    with open(os.path.join(HERE, "requirements.txt")) as f:
        return [l.strip() for l in f if l.strip() and not l.startswith("#")]


def check_imports():
    missing = []
    for pin in pins():
        name, version = pin.split("==")
        try:
            mod = __import__(name)
        except ImportError:
            missing.append(f"{name} (not installed)")
            continue
        have = getattr(mod, "__version__", None)
        if have is None:
            from importlib.metadata import version as v

            have = v(name)
        if have != version:
            missing.append(f"{name} {have} (the tests pin {version})")
    if missing:
        print(
            "missing: " + ", ".join(missing) + ". Install them with: python3 -m pip install -r "
            + os.path.relpath(os.path.join(HERE, "requirements.txt"))
            + " (scripts/test-all does this before cargo test)",
            file=sys.stderr,
        )
        sys.exit(2)


def parse_candump(path):
    """(time ns, id, data bytes) of each data line of a candump log."""
    out = []
    pat = re.compile(r"^\((\d+)\.(\d+)\) (\S+) ([0-9A-Fa-f]+)(##|#)([0-9A-Fa-f]*)")
    with open(path) as f:
        for line in f:
            m = pat.match(line)
            if not m:
                continue
            sec, frac, _iface, ident, sep, payload = m.groups()
            t = int(sec) * 10**9 + int(frac.ljust(9, "0"))
            if sep == "##":
                payload = payload[1:]  # the CAN FD flags nibble
            out.append((t, int(ident, 16), bytes.fromhex(payload)))
    return out


def json_type_ok(ty, v):
    types = ty if isinstance(ty, list) else [ty]
    for t in types:
        if t == "boolean" and isinstance(v, bool):
            return True
        if t == "integer" and isinstance(v, int) and not isinstance(v, bool):
            return True
        if t == "number" and isinstance(v, (int, float)) and not isinstance(v, bool):
            return True
        if t == "null" and v is None:
            return True
        if t == "string" and isinstance(v, str):
            return True
    return False


def read_mcap(path, log):
    from mcap.reader import make_reader

    frames = parse_candump(log)
    by_id = {}
    for t, i, d in frames:
        by_id.setdefault(i, []).append((t, d))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.id: json.loads(s.data) for s in summary.schemas.values()}
        channels = summary.channels
        topics = [c.topic for c in channels.values()]
        assert len(topics) == len(set(topics)), f"one channel per topic: {topics}"
        seen = {}
        bad_types = []
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            doc = json.loads(message.data)
            sch = schemas[channel.schema_id]
            for key in sch.get("required", []):
                assert key in doc, f"{channel.topic}: no `{key}` in {doc}"
            sig_props = sch["properties"].get("signals", {}).get("properties", {})
            for name, v in doc.get("signals", {}).items():
                if not json_type_ok(sig_props[name]["type"], v):
                    bad_types.append((channel.topic, name, v))
            fr = doc["frame"]
            seen.setdefault(channel.topic, []).append(
                (message.log_time, fr["id"], bytes.fromhex(fr["data"]), doc)
            )
        assert not bad_types, f"values not of their schema's type: {bad_types[:5]}"
    per_topic = {}
    for topic, msgs in seen.items():
        ids = {i for _, i, _, _ in msgs}
        if topic != "/unknown_frames":
            assert len(ids) == 1, f"{topic}: frames of several ids {ids}"
            (ident,) = ids
            want = by_id.get(ident, [])
            got = [(t, d) for t, _, d, _ in msgs]
            assert got == want, (
                f"{topic}: {len(got)} messages, the log has {len(want)} frames of id "
                f"{ident:#x}; first difference at "
                f"{next((k for k, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))}"
            )
        per_topic[topic] = len(msgs)
    # The estimates' signals against the bytes of the frames, by the DBC's layout
    # (dbc/gateway.dbc: HodoAccel float32 at bit 32, HodoValid bit 224, Counter bits 368..375).
    import struct

    est = seen.get("/Joint1_Estimates", [])
    for _, _, data, doc in est:
        s = doc["signals"]
        # float32 values are written as the shortest decimal that reads back to the same float32.
        (hodo,) = struct.unpack_from("<f", data, 4)
        got = s["HodoAccel"]
        ok = (math.isnan(hodo) and got is None) or struct.unpack("<f", struct.pack("<f", got))[0] == hodo
        assert ok, (s, hodo)
        assert s["HodoValid"] is bool(data[28] & 1)
        assert s["Counter"] == data[46]
        assert doc["units"]["HodoAccel"] == "rad/s^2"
    hodo_schema = next(s for s in schemas.values() if s.get("title") == "Joint1_Estimates")
    unit = hodo_schema["properties"]["signals"]["properties"]["HodoAccel"]["unit"]
    print(
        json.dumps(
            {
                "topics": per_topic,
                "messages": sum(per_topic.values()),
                "log_frames": len(frames),
                "estimates_checked": len(est),
                "hodo_unit": unit,
                "hodo_valid_share": sum(d["signals"]["HodoValid"] for _, _, _, d in est)
                / max(1, len(est)),
            },
            sort_keys=True,
        )
    )


def read_csv(path):
    with open(path) as f:
        header = f.readline().rstrip("\n").split(",")
        rows = [l.rstrip("\n").split(",") for l in f if l.strip()]
    return header, rows


def read_parquet(path, csv_path):
    import duckdb
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    schema = table.schema
    meta = {k.decode(): v.decode() for k, v in (schema.metadata or {}).items()}
    assert schema.field("time").type == pa.timestamp("ns", tz="UTC"), schema.field("time").type
    types = {
        "Joint1_Estimates.HodoAccel": pa.float32(),
        "Joint1_Estimates.HodoValid": pa.bool_(),
        "Joint1_Estimates.Counter": pa.int64(),
        "Joint1_Estimates:fresh": pa.bool_(),
        "Joint1_Accelerometer.AxisX": pa.float64(),
        "GatewayStatus:fresh": pa.bool_(),
    }
    for name, ty in types.items():
        assert schema.field(name).type == ty, (name, schema.field(name).type, ty)
    assert meta["unit:Joint1_Estimates.HodoAccel"] == "rad/s^2", meta
    assert meta["unit:Joint1_Accelerometer.AxisX"] == "V", meta
    header, rows = read_csv(csv_path)
    signal_cols = [c for c in schema.names if c != "time" and not c.endswith(":fresh")]
    assert header == ["time"] + signal_cols, "the Parquet signal columns are the CSV's, in order"
    # The Parquet rows start at the first period with a value, the CSV's once every column has
    # one: the Parquet's leading rows have a null each, the rest are the CSV's, without nulls.
    lead = table.num_rows - len(rows)
    assert lead >= 0, (table.num_rows, len(rows))
    times = table.column("time").cast(pa.int64()).to_pylist()
    for k, r in enumerate(rows):
        sec, frac = r[0].split(".")
        assert times[lead + k] == int(sec) * 10**9 + int(frac.ljust(9, "0")), (k, times[lead + k], r[0])
    cols = {name: table.column(name).to_pylist() for name in signal_cols}
    for k in range(lead):
        assert any(cols[n][k] is None for n in signal_cols), f"leading row {k} has no null"
    mismatches = 0
    for c, name in enumerate(signal_cols, start=1):
        col = cols[name][lead:]
        ty = schema.field(name).type
        for k, r in enumerate(rows):
            text, v = r[c], col[k]
            if v is None:
                mismatches += 1
                continue
            if ty == pa.bool_():
                ok = v == (text == "1")
            elif ty == pa.float32():
                # The CSV prints the float32 value widened to float64, as cantools does.
                ok = (math.isnan(v) and text == "nan") or float(text) == v
            else:
                ok = float(text) == v if ty == pa.float64() else int(text) == v
            if not ok:
                mismatches += 1
    assert mismatches == 0, f"{mismatches} cells differ from the CSV"
    # DuckDB reads the same file: row count, the schema's types and a sum.
    con = duckdb.connect()
    n, s = con.execute(
        f"SELECT count(*), sum(\"Joint1_Estimates.HodoAccel\"::DOUBLE) FROM read_parquet('{path}')"
    ).fetchone()
    assert n == table.num_rows, (n, table.num_rows)
    py_sum = sum(float(x) for x in cols["Joint1_Estimates.HodoAccel"] if x is not None)
    assert math.isclose(s, py_sum, rel_tol=1e-12, abs_tol=1e-9), (s, py_sum)
    duck_types = dict(
        con.execute(f"SELECT column_name, column_type FROM (DESCRIBE SELECT * FROM read_parquet('{path}'))").fetchall()
    )
    kv = con.execute(
        f"SELECT value::VARCHAR FROM parquet_kv_metadata('{path}') WHERE key::VARCHAR = 'unit:Joint1_Estimates.HodoAccel'"
    ).fetchall()
    fresh = table.column("GatewayStatus:fresh").to_pylist()
    print(
        json.dumps(
            {
                "rows": table.num_rows,
                "leading_rows": lead,
                "columns": len(schema.names),
                "duckdb_rows": n,
                "duckdb_time_type": duck_types["time"],
                "duckdb_hodo_type": duck_types["Joint1_Estimates.HodoAccel"],
                "duckdb_unit": kv[0][0] if kv else None,
                "status_fresh_share": sum(fresh) / max(1, len(fresh)),
                "estimates_fresh_share": sum(table.column("Joint1_Estimates:fresh").to_pylist())
                / max(1, table.num_rows),
            },
            sort_keys=True,
        )
    )


def unfiltered(path):
    """An export without --filter of a sensor-only log: the messages that never came (operator
    panel, truth) are all-null columns and never fresh; every other column is null only in a
    leading run of rows (before its message's first frame), non-null from there on."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    names = table.schema.names
    fresh = {n[: -len(":fresh")]: table.column(n).to_pylist() for n in names if n.endswith(":fresh")}
    never, leading = [], {}
    for msg, f in fresh.items():
        sigs = [n for n in names if n.startswith(msg + ".")]
        first = next((k for k, x in enumerate(f) if x), None)
        for n in sigs:
            col = table.column(n).to_pylist()
            if first is None:
                assert all(v is None for v in col), f"{n}: a value without a fresh frame"
                continue
            lead = next(k for k, v in enumerate(col) if v is not None)
            # A value comes with the message's first fresh frame, and is held from there on.
            assert lead == first, (n, lead, first)
            assert all(v is not None for v in col[lead:]), f"{n}: a null after its first value"
            leading[n] = lead
        if first is None:
            never.append(msg)
    print(
        json.dumps(
            {
                "rows": table.num_rows,
                "never": sorted(never),
                "leading": leading,
                "first_row_nulls": sum(1 for n in leading if leading[n] > 0),
            },
            sort_keys=True,
        )
    )


def fleet(doc, folder):
    import duckdb
    import numpy as np
    import pyarrow.parquet as pq

    with open(doc) as f:
        text = f.read()
    m = re.search(r"```sql\n(.*?)```", text, re.S)
    assert m, f"{doc}: no ```sql block"
    sql = m.group(1)
    os.chdir(folder)
    con = duckdb.connect()
    res = con.execute(sql)
    cols = [d[0] for d in res.description]
    rows = [dict(zip(cols, r)) for r in res.fetchall()]
    ref = {}
    for name in sorted(os.listdir("fleet")):
        t = pq.read_table(os.path.join("fleet", name))
        keep = (
            np.array(t.column("Joint1_Estimates.HodoValid").to_pylist(), dtype=bool)
            & np.array(t.column("Joint1_Estimates.FusedValid").to_pylist(), dtype=bool)
            & np.array(t.column("Joint1_Estimates:fresh").to_pylist(), dtype=bool)
        )
        d = (
            t.column("Joint1_Estimates.HodoAccel").to_numpy().astype(np.float64)
            - t.column("Joint1_Estimates.FusedAccel").to_numpy().astype(np.float64)
        )[keep]
        ref[name] = {"rows": int(keep.sum()), "rms": float(np.sqrt(np.mean(d * d)))}
    print(json.dumps({"sql": rows, "reference": ref}, sort_keys=True, default=str))


def main():
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "check-imports":
        check_imports()
    elif cmd == "mcap":
        read_mcap(sys.argv[2], sys.argv[3])
    elif cmd == "parquet":
        read_parquet(sys.argv[2], sys.argv[3])
    elif cmd == "unfiltered":
        unfiltered(sys.argv[2])
    elif cmd == "fleet":
        fleet(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
