//! Which robot each scenario simulates, the gateway config that fits it, and the check that a
//! given config describes that robot (joint count and link lengths).

use hodo_estimation::estimator::EstimatorConfig;
use hodo_gateway::config::{ConfigError, GatewayConfig, ValidatedConfig};
use hodo_model::ChainModel;
use vcan_sim::scenario::Robot;
use vcan_sim::Scenario;

/// `config/load3.toml`: the robust estimator of `tests/integration/force_load3.rs` as its own closed loop
/// (10–50 kg load at 1 kHz, the estimation phase only), with the accelerometer-aided velocity.
const LOAD3_TOML: &str = include_str!("../../../config/load3.toml");

/// `config/load3-comanip.toml`: `load3`'s estimation core with the scenario's joint friction and
/// the admittance assist.
const LOAD3_COMANIP_TOML: &str = include_str!("../../../config/load3-comanip.toml");

/// `config/comanip.toml`, the 2-link arm of Lichiardopol et al.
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
        Robot::Rehab3link if s.name == "load3-comanip" => (
            GatewayConfig::parse(LOAD3_COMANIP_TOML, "config/load3-comanip.toml")?,
            "config/load3-comanip.toml (the admittance assist)",
        ),
        Robot::Rehab3link if s.name.starts_with("load3") => (
            GatewayConfig::parse(LOAD3_TOML, "config/load3.toml")?,
            "config/load3.toml (the robust estimator as its own closed loop)",
        ),
        Robot::Rehab3link => (
            GatewayConfig::embedded_default()?,
            "the embedded default (config/default.toml)",
        ),
        Robot::Arm2link if s.name.starts_with("load") => {
            // Lichiardopol et al., Sec. 5.1.2: the arm holds the load under its position controller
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
    let have = &v.params.estimator().model;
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
