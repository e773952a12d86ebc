//! Commissioning → identify on simulated robots unlike the model (`vcan-sim/scenarios/robot-*.toml`
//! over the built-in `commissioning`): the identified parameters against the robot's truth,
//! within the stated tolerances and within 3σ.
//!
//! The engine's sensor samples go straight into [`CycleInput`]s (no CAN frames: the CLI test
//! covers the log path). `fast_robot_b` runs a shortened procedure in the debug profile; the
//! four robots over three seeds with the full procedure are `#[ignore]`d, a separate run
//! (139 s in the debug profile): `cargo test -p hodo-identify --test identify robots:: -- --ignored --nocapture`.

use crate::common::{assert_checks, checks, identify_run, robot, Check, SHORT};
use hodo_identify::Identified;

fn run_robot(name: &str, extra: &str, seed: u64) -> (Identified, Vec<Check>) {
    let spec = robot(name, extra, "commissioning");
    let id = identify_run(&spec, seed);
    let c = checks(&spec, &id);
    (id, c)
}

/// Robot B: soft springs, zeros off by up to 500 counts, the payload four times link 3's own
/// gravity moment (which makes the link zeros a nonlinear fit).
#[test]
fn fast_robot_b() {
    let (id, c) = run_robot("robot-b", SHORT, 1);
    eprintln!(
        "κ {:.1} static κ {:?} residual {:?} held out {:?} rows {:?}",
        id.condition, id.static_condition, id.residual_rms_nm, id.validation_rms_nm, id.rows
    );
    assert!(id.stiffness_identified);
    assert_checks("robot-b short", &c);
}

#[test]
#[ignore = "the four robots over three seeds with the full procedure: a separate run (139 s in debug)"]
fn four_robots_three_seeds() {
    for name in ["robot-a", "robot-b", "robot-c", "robot-d"] {
        for seed in 1..=3 {
            let (id, c) = run_robot(name, "", seed);
            eprintln!(
                "{name} seed {seed}: κ {:.1}, residual {:?}, held out {:?}",
                id.condition, id.residual_rms_nm, id.validation_rms_nm
            );
            assert_checks(&format!("{name}/{seed}"), &c);
        }
    }
}
