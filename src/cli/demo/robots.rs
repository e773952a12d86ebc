//! Which robot each scenario simulates, the gateway config that fits it, and the check that a
//! given config describes that robot (joint count and link lengths).

use hodo_estimation::estimator::EstimatorConfig;
use hodo_estimation::model::ChainModel;
use hodo_gateway::config::{ConfigError, GatewayConfig, ValidatedConfig};
use vcan_sim::scenario::Robot;
use vcan_sim::Scenario;

/// The robust estimator and assist loop of `tests/force_load3.rs` (10–50 kg load at 1 kHz, one
/// long estimation phase), with the accelerometer-aided velocity.
const LOAD3_TOML: &str = "\
[force.robust]
gains = [4000.0, -1.0]
mass_min_kg = 10.0
mass_max_kg = 50.0
acceleration = \"numdiff\"
numdiff_tau_s = 0.003
velocity = \"accelerometer_aided\"
[force.assist]
enabled = true
cycle_s = 9.0
estimation_s = 4.5
phi = 0.0
allow_on_gravity_robot = true
max_torque_nm = [3000.0, 3000.0, 3000.0]
max_rate_nm_per_s = [1e7, 1e7, 1e7]
enable_timeout_s = 0.010
";

/// `config/comanip.toml`, the 2-link arm of paper 002.
const COMANIP_TOML: &str = include_str!("../../../config/comanip.toml");

/// The robot model a scenario simulates (the simulator's nominal model).
fn scenario_model(s: &Scenario) -> ChainModel {
    match s.spec.robot {
        Robot::Rehab3link => ChainModel::rehab_3link(),
        Robot::SingleJoint => ChainModel::single_joint_sec4(),
        Robot::Arm2link => ChainModel::arm_2link_paper2(),
    }
}

/// The gateway config that fits a scenario's robot, and how to name it in messages.
pub fn scenario_config(s: &Scenario) -> Result<(GatewayConfig, &'static str), ConfigError> {
    Ok(match s.spec.robot {
        Robot::Rehab3link if s.name.starts_with("load3") => (
            GatewayConfig::parse(LOAD3_TOML, "demo's load3 config")?,
            "the embedded default with the robust estimator and assist of tests/force_load3.rs",
        ),
        Robot::Rehab3link => (
            GatewayConfig::embedded_default()?,
            "the embedded default (config/default.toml)",
        ),
        Robot::Arm2link if s.name.starts_with("load") => {
            // Paper 002 Sec. 5.1.2: the arm holds the load under its position controller
            // (no assist), on springs of 2e4 N·m/rad.
            let mut c = GatewayConfig::parse(COMANIP_TOML, "config/comanip.toml")?;
            c.force.assist.enabled = false;
            if let Some(e) = c.estimator.as_mut() {
                for j in &mut e.joints {
                    j.stiffness_nm_per_rad = 2.0e4;
                }
            }
            (
                c,
                "config/comanip.toml with the assist off and the SEA stiffness 2e4 N·m/rad of `load`",
            )
        }
        Robot::Arm2link => (
            GatewayConfig::parse(COMANIP_TOML, "config/comanip.toml")?,
            "config/comanip.toml",
        ),
        Robot::SingleJoint => {
            let mut c = GatewayConfig::embedded_default()?;
            c.roles.joints.truncate(1);
            c.estimator = Some(EstimatorConfig::single_joint_sec4());
            (
                c,
                "the embedded default reduced to one joint (EstimatorConfig::single_joint_sec4)",
            )
        }
    })
}

/// `Err(why)` when the config's robot is not the scenario's: joint count and link lengths.
pub(super) fn check_robot(v: &ValidatedConfig, s: &Scenario) -> Result<(), String> {
    let want = scenario_model(s);
    let have = &v.params.estimator.model;
    let lengths = |m: &ChainModel| -> Vec<f64> { m.links().iter().map(|l| l.length_m).collect() };
    let (a, b) = (lengths(have), lengths(&want));
    if a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 1e-9) {
        Ok(())
    } else {
        Err(format!(
            "describes a {}-joint robot with links {a:?} m, but scenario `{}` simulates a {}-joint robot with links {b:?} m",
            a.len(),
            s.name,
            b.len()
        ))
    }
}
