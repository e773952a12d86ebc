//! `hodo-gateway check-config` via the built binary: the embedded default, the robot example,
//! and invalid configs (exit 3 with file:line:column and what was expected).

use crate::support;

use std::path::Path;
use std::process::Output;
use support::{hodo_gateway, TempDir};

fn check(args: &[&std::ffi::OsStr]) -> (Option<i32>, String, String) {
    let o: Output = hodo_gateway()
        .arg("check-config")
        .args(args)
        .output()
        .expect("run");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn embedded_default_passes_and_prints_what_it_derived() {
    let (code, out, err) = check(&[]);
    assert_eq!(code, Some(0), "{out}{err}");
    for needle in [
        "Hurwitz",
        "second-order sections",
        "Theorem 2",
        "Joint2_MotorEncoder (0x103)",
        "bounded wait 600",
        "all checks passed",
        "observer design",
        "HODO bandwidth 24.26 Hz",
    ] {
        assert!(out.contains(needle), "missing `{needle}` in:\n{out}");
    }
    // Three sections of the 5th-order 50 Hz Butterworth at 1 kHz; first b0 as SciPy's butter(5, 50, fs=1000, output='sos').
    assert!(out.contains("+5.979578037000e-5"), "{out}");
    // Bus load of both buses, as `hodo-gateway busload` computes it (dbc/README.md figures).
    assert!(
        out.contains("bus load sensors (SensorBus): 48.42 %"),
        "{out}"
    );
    assert!(
        out.contains("bus load gateway (GatewayBus): 68.27 %"),
        "{out}"
    );
    // The NDOB baseline of the defaults ([force.ndob]: 9 kg, c = 50 1/s, 50/2π Hz).
    assert!(
        out.contains("NDOB baseline")
            && out.contains("nominal load 9 kg, L = c I with c = 50 1/s")
            && out.contains("7.96 Hz"),
        "{out}"
    );
}

#[test]
fn robot_example_passes() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/robot.toml");
    let (code, out, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("sensors = can0, gateway = can1"), "{out}");
}

#[test]
fn comanip_example_passes_and_reports_the_1khz_design() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/comanip.toml");
    let (code, out, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("estimator: 2 joints"), "{out}");
    assert!(
        out.contains("gains K_0..K_p = [3500.0, -1.0], load 10..50 kg"),
        "{out}"
    );
    assert!(
        out.contains("Theorem 4 (T_0 = 0.025 s)") && out.contains("): ISS"),
        "{out}"
    );
    assert!(
        out.contains("velocity: accelerometer_aided, f_c = 3 Hz"),
        "{out}"
    );
}

/// The admittance assist's file is accepted on the vertical robot without
/// `allow_on_gravity_robot`, and the report names the law and its parameters instead of paper
/// 002's assist loop model; the same file with Lichiardopol et al.'s law is refused (exit 3) with
/// the reason and the way out.
#[test]
fn load3_comanip_admittance_passes_and_the_multiplexed_law_is_refused_there() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/load3-comanip.toml");
    let (code, out, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(
        out.contains("assist law: admittance")
            && out.contains("virtual mass 3 kg, damping 50 N*s/m, deadband 1 N")
            && out.contains("measured over the first 0.45 s")
            && out.contains("largest pole |z| = 0.9826 (stable")
            && !out.contains("assist loop model (velocity"),
        "{out}"
    );
    let dir = TempDir::new("check-config");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("law = \"admittance\"", "law = \"multiplexed\"");
    let f = dir.path().join("multiplexed.toml");
    std::fs::write(&f, text).unwrap();
    let (code, out, err) = check(&[f.as_os_str()]);
    assert_eq!(code, Some(3), "{out}{err}");
    assert!(
        err.contains("force.assist.enabled")
            && err.contains("gravity in its plane")
            && err.contains("law = \"admittance\""),
        "{err}"
    );
}

#[test]
fn aided_velocity_without_gravity_compensation_is_exit_3() {
    let dir = TempDir::new("check-config");
    let p = dir.write(
        "aided.toml",
        // The compensation is on by default; this config turns it off explicitly.
        "[force.robust]\nvelocity = \"accelerometer_aided\"\n[estimator.accelerometer]\ngravity_compensation = false\n",
    );
    let (code, _, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("force.robust.velocity") && err.contains("gravity_compensation = true"),
        "{err}"
    );
}

#[test]
fn unknown_key_is_exit_3_with_line_and_column() {
    let dir = TempDir::new("check-config");
    let p = dir.write(
        "unknown.toml",
        "[interfaces]\nsensors = \"can0\"\n\n[cycle]\n  bounded_wiat_us = 500\n",
    );
    let (code, _, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains(&format!("{}:5:3:", p.display())), "{err}");
    assert!(
        err.contains("bounded_wiat_us") && err.contains("bounded_wait_us"),
        "says what was expected: {err}"
    );
}

#[test]
fn syntax_error_and_wrong_type_name_line_and_column() {
    let dir = TempDir::new("check-config");
    let p = dir.write("syntax.toml", "[realtime]\nmlockall = yes\n");
    let (code, _, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains(":2:12:"), "{err}");
    let p2 = dir.write("type.toml", "[[roles.joints]]\nmotor_encoder = 1\n");
    let (code, _, err) = check(&[p2.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains(":2:17:") && err.contains("string"), "{err}");
}

#[test]
fn out_of_range_values_and_unknown_messages_are_exit_3() {
    let dir = TempDir::new("check-config");
    let p = dir.write("range.toml", "[cycle]\nbounded_wait_us = 5000\n");
    let (code, _, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("cycle.bounded_wait_us") && err.contains("expected"),
        "{err}"
    );
    let p2 = dir.write("role.toml", "[[roles.joints]]\nmotor_encoder = \"NoSuchMsg\"\nlink_encoder = \"Joint1_LinkEncoder\"\naccelerometer = \"Joint1_Accelerometer\"\nestimates = \"Joint1_Estimates\"\n");
    let (code, _, err) = check(&[p2.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("NoSuchMsg"), "{err}");
    let p3 = dir.write("est.toml", "[estimator]\nfs_hz = -1.0\n");
    let (code, _, err) = check(&[p3.as_os_str()]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("fs_hz"), "{err}");
    let (code, _, _) = check(&[std::ffi::OsStr::new("/nonexistent/x.toml")]);
    assert_eq!(code, Some(4), "an unreadable config is an I/O error");
}

#[test]
fn missing_config_is_exit_4_naming_the_file() {
    let (code, _, err) = check(&[std::ffi::OsStr::new("/nonexistent/x.toml")]);
    assert_eq!(code, Some(4), "{err}");
    assert!(err.contains("/nonexistent/x.toml"), "{err}");
}

/// HODO gains that break the Routh condition on joints 1..=3 (huge K5, K6).
const NOT_HURWITZ: &str = "[estimator.observer.hodo]\nk1 = [1.0, 1.0, 1.0]\nk2 = [1.0, 1.0, 1.0]\nk3 = [1.0, 1.0, 1.0]\nk4 = [1.0, 1.0, 1.0]\nk5 = [1e3, 1e3, 1e3]\nk6 = [1e3, 1e3, 1e3]\nl1_rad_s = [1.0, 1.0, 1.0]\n";

#[test]
fn gains_that_are_not_hurwitz_print_the_full_report_and_exit_1() {
    let dir = TempDir::new("check-config");
    let p = dir.write("hurwitz.toml", NOT_HURWITZ);
    let (code, out, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(out.contains("joint 1: NOT Hurwitz"), "{out}");
    // The rest of the report is there too.
    for needle in ["second-order sections", "Theorem 2", "bus load gateway"] {
        assert!(out.contains(needle), "missing `{needle}` in:\n{out}");
    }
    assert!(
        out.contains("check-config: FAILED: HODO gains of joint 1 are not Hurwitz"),
        "{out}"
    );
    assert!(!out.contains("all checks passed"), "{out}");
    // `replay` still refuses such a config.
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/logs/robot_5ms.log");
    let o = support::replay(&log, dir.path().join("out.log"))
        .arg("--config")
        .arg(&p)
        .output()
        .expect("run");
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("not Hurwitz"));
}

#[test]
fn estimator_rate_that_does_not_match_the_cycle_is_exit_1() {
    let dir = TempDir::new("check-config");
    let p = dir.write("fs.toml", "[estimator]\nfs_hz = 500.0\n");
    let (code, out, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        out.contains(
            "FAILED: estimator.fs_hz = 500 Hz does not match cycle.sample_period_us = 1000"
        ),
        "{out}"
    );
}

#[test]
fn cpu_affinity_naming_a_cpu_absent_here_is_a_warning() {
    let dir = TempDir::new("check-config");
    // 1023 is within CPU_SETSIZE (so the config is valid) but not a CPU of this machine.
    let p = dir.write("cpu.toml", "[realtime]\ncpu_affinity = [1023]\n");
    let (code, out, err) = check(&[p.as_os_str()]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(
        out.contains("WARNING: realtime.cpu_affinity: CPU [1023] not available"),
        "{out}"
    );
    // The same advice, the same way, from a command that computes with the config.
    let log =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/runtime/case2_faults_300ms.log");
    let o = hodo_gateway()
        .arg("replay")
        .arg(&log)
        .arg("--config")
        .arg(&p)
        .arg("-o")
        .arg(dir.path().join("out.log"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("warning: ")
            && err.contains("realtime.cpu_affinity: CPU [1023] not available"),
        "{err}"
    );
}

/// What `check-config` fails, every command that computes with the config refuses as an
/// invalid config (exit 3), naming the check: an estimator rate that is not the cycle's, and
/// robust-force gains that fail Theorem 2 (a decay rate above the largest feasible one).
#[test]
fn configs_that_fail_a_check_are_refused_by_replay_report_and_demo() {
    let dir = TempDir::new("check-config");
    let log =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/runtime/case2_faults_300ms.log");
    for (name, text, needle) in [
        (
            "fs.toml",
            "[estimator]\nfs_hz = 500.0\n",
            "does not match cycle.sample_period_us",
        ),
        (
            "rho.toml",
            "[force.robust]\nrho_target = 1e9\n",
            "Theorem 2",
        ),
    ] {
        let p = dir.write(name, text);
        let (code, out, err) = check(&[p.as_os_str()]);
        assert_eq!(code, Some(1), "{name}: {out}{err}");
        let runs: [Vec<std::ffi::OsString>; 3] = [
            vec![
                "replay".into(),
                log.clone().into(),
                "-o".into(),
                dir.path().join("out.log").into(),
            ],
            vec![
                "report".into(),
                log.clone().into(),
                "-o".into(),
                dir.path().join("report").into(),
            ],
            vec!["demo".into(), "--duration".into(), "2".into()],
        ];
        for args in runs {
            let o = hodo_gateway()
                .args(&args)
                .arg("--config")
                .arg(&p)
                .output()
                .expect("run");
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(3), "{name} {args:?}: {err}");
            assert!(
                err.contains(needle) && err.contains(name),
                "{name} {args:?}: {err}"
            );
        }
        assert!(!dir.path().join("out.log").exists());
    }
}
