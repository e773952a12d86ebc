//! `hodo-gateway identify` on a candump log of a shortened commissioning run of robot B
//! (`vcan-sim/scenarios/robot-b.toml`): the output is a config `check-config` accepts, with the
//! identified encoder zeros and stiffness, commented; an existing output is kept without
//! `--force`; a log without the procedure is refused with exit 3, naming what is missing.

use std::path::Path;
use vcan_sim::{Scenario, Simulator};

const SHORT: &str = "\n[trajectory.commissioning]\npose_levels = 2\nhold_s = 1.5\n[trajectory.commissioning.excitation]\nperiods = 2\n";

fn write_log(spec: vcan_sim::scenario::ScenarioSpec, samples: usize, path: &Path) {
    let mut sim = Simulator::new(&Scenario::from_spec(spec), 1).expect("sim");
    std::fs::write(path, crate::support::candump_log(&mut sim, samples)).expect("log");
}

fn identify(args: &[&str]) -> std::process::Output {
    crate::support::hodo_gateway()
        .arg("identify")
        .args(args)
        .output()
        .expect("runs")
}

#[test]
fn identify_writes_a_valid_commented_config() {
    let dir = std::env::temp_dir().join(format!("hodo-identify-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let robot = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/vcan-sim/scenarios/robot-b.toml"
    );
    let text = std::fs::read_to_string(robot).expect("robot") + SHORT;
    let spec = vcan_sim::scenario::parse_toml_with_base(&text, robot, Some("commissioning"))
        .expect("spec");
    let c = spec.trajectory.commissioning.clone().expect("procedure");
    let program =
        vcan_sim::scenario::commissioning::Program::layout(spec.robot, &spec.trajectory.q0_rad, &c);
    let first = program.iter().find(|s| s.payload).expect("payload");
    let last = program.iter().rev().find(|s| s.payload).expect("payload");
    let window = format!("{},{}", first.t0_s, last.t1_s);
    let log = dir.join("comm.log");
    write_log(spec.clone(), (spec.duration_s * 1000.0) as usize, &log);
    let out = dir.join("robot.toml");
    let _ = std::fs::remove_file(&out);
    let (log_s, out_s) = (log.to_str().unwrap(), out.to_str().unwrap());
    let args = [
        "--payload-kg",
        "2",
        "--payload-at-m",
        "0.2,0",
        "--payload-window-s",
        &window,
        "-o",
        out_s,
    ];
    let r = identify(&[&[log_s][..], &args].concat());
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let cfg = std::fs::read_to_string(&out).expect("written");
    // Robot B's true link zeros and stiffness, within a few counts and 1 %.
    let parsed = hodo_gateway::config::GatewayConfig::parse(&cfg, out_s).expect("parses");
    let e = parsed.estimator.expect("estimator");
    for (j, (zero, k)) in [(3500, 660.0), (131400, 510.0), (8700, 270.0)]
        .into_iter()
        .enumerate()
    {
        let got = e.joints[j].link_encoder.zero_offset_counts as i64;
        assert!((got - zero).abs() <= 10, "joint {}: link zero {got}", j + 1);
        let gk = e.joints[j].stiffness_nm_per_rad;
        assert!(
            (gk - k).abs() <= 0.01 * k,
            "joint {}: stiffness {gk}",
            j + 1
        );
    }
    assert!(cfg.contains("# identified"), "{cfg}");
    assert!(cfg.contains("# kept from the base"), "{cfg}");
    let check = crate::support::hodo_gateway()
        .args(["check-config", out_s])
        .output()
        .expect("runs");
    assert_eq!(
        check.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&check.stdout)
    );
    // No overwrite without --force.
    let again = identify(&[&[log_s][..], &args].concat());
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    // A log without the procedure: exit 3, naming what is missing, nothing written.
    let still = dir.join("still.log");
    let mut case1 = vcan_sim::scenario::builtin_spec("case1").expect("case1");
    case1.trajectory.lift_joints.clear();
    write_log(case1, 3000, &still);
    let out2 = dir.join("none.toml");
    let r = identify(&[still.to_str().unwrap(), "-o", out2.to_str().unwrap()]);
    assert_eq!(
        r.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("not identifiable"));
    assert!(!out2.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
