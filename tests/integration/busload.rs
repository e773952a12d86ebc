//! Bus load of the project's catalogue (must fit the 1 kHz cycle) and the `busload` command.

use hodo_can::busload::{bus_load, fd_frame_bits, FrameBits};
use hodo_can::dbc::Database;
use support::{hodo_gateway, isclose};

use crate::support;

const LIMIT_PERCENT: f64 = 80.0;

#[test]
fn catalogue_fits_every_bus() {
    for db in Database::builtin().unwrap() {
        let load = bus_load(&db);
        assert!(
            load.load_percent <= LIMIT_PERCENT,
            "{}: {:.2} % > {LIMIT_PERCENT} %",
            load.name,
            load.load_percent
        );
        assert!(load.bitrate_from_dbc, "{}: Baudrate missing", load.origin);
        assert_eq!(load.data_bitrate, Some(5_000_000), "{}", load.origin);
        assert!(
            load.aperiodic().next().is_none(),
            "{}: every catalogue message has a period",
            load.origin
        );
    }
}

/// Hand-computed figures (see the module doc of `busload` and dbc/README.md).
#[test]
fn catalogue_figures_by_hand() {
    let dbs = Database::builtin().unwrap();
    let by = |name: &str| dbs.iter().map(bus_load).find(|l| l.name == name).unwrap();
    // Sensor bus: 6 encoders (5 bytes) + 3 accelerometers (8 bytes), FD+BRS, 1 kHz:
    // 6 · (35 µs + 84/5 µs) + 3 · (35 µs + 114/5 µs) = 310.8 + 173.4 = 484.2 µs per ms.
    assert!(isclose(by("SensorBus").load_percent, 48.42, 1e-9));
    // Gateway bus: classic 2-byte enable 75 µs, 16-byte command 35 + 38.8, 3 × 48-byte
    // estimates 3 · (35 + 103.8), 32-byte force 35 + 71.8, 32-byte status every 10 ms 10.68.
    assert!(isclose(
        by("GatewayBus").load_percent,
        (75.0 + 73.8 + 416.4 + 106.8 + 10.68) / 10.0,
        1e-9
    ));
    // Truth bus: extended ids, 58 arbitration bits; 3 × 24 bytes + 1 × 16 bytes.
    assert!(isclose(
        by("TruthBus").load_percent,
        (3.0 * (58.0 + 55.8) + (58.0 + 38.8)) / 10.0,
        1e-9
    ));
    assert_eq!(
        fd_frame_bits(false, 32),
        FrameBits {
            nominal_bits: 35,
            data_bits: 359
        }
    );
}

#[test]
fn classic_formula_on_a_fixture() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/dbc/overloaded.dbc");
    let load = bus_load(&Database::load(std::path::Path::new(path)).unwrap());
    // 2 × 135 bits per ms + 120 bits per 100 ms at 250 kbit/s.
    assert!(isclose(
        load.load_percent,
        (2.0 * 135.0 * 1000.0 + 1200.0) / 250_000.0 * 100.0,
        1e-12
    ));
    assert_eq!(load.messages[2].bits.total(), 80 + 10 * 4);
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = hodo_gateway()
        .arg("busload")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn command_prints_every_bus_and_passes() {
    let (code, out, err) = run(&[]);
    assert_eq!(code, 0, "{out}{err}");
    for needle in [
        "Bus SensorBus",
        "Bus GatewayBus",
        "Bus TruthBus",
        "load: 48.42 %",
        "load: 68.27 %",
        "load: 43.82 %",
        "Joint2_Estimates",
        "FD+BRS",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in\n{out}");
    }
}

#[test]
fn command_fails_over_limit() {
    let (code, out, _) = run(&["--dbc", "tests/data/dbc/overloaded.dbc"]);
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains("OVER LIMIT") && out.contains("108.48 %"),
        "{out}"
    );
    // The same catalogue passes with a higher limit; the builtin one fails a tiny limit.
    assert_eq!(
        run(&["--dbc", "tests/data/dbc/overloaded.dbc", "--limit", "200"]).0,
        0
    );
    assert_eq!(run(&["--limit", "50"]).0, 1);
}

#[test]
fn command_rejects_malformed_and_missing_dbc() {
    let (code, _, err) = run(&["--dbc", "tests/data/dbc/malformed.dbc"]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("tests/data/dbc/malformed.dbc") && err.contains("line 10"),
        "{err}"
    );
    let (code, _, err) = run(&["--dbc", "tests/data/dbc/no-such-file.dbc"]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("no-such-file.dbc"), "{err}");
    assert_eq!(run(&["--limit", "abc"]).0, 2);
}
