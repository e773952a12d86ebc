//! What the gateway accepts for a given estimation core: [`ForceParams::for_estimator`] is
//! [`ForceParams::from_config`] plus the checks that need the estimator's own parameters (its
//! robot's gravity, its accelerometer compensation, its output filter for the loop model).
//!
//! The rules, each with the measurement behind it:
//! - `force.robust.velocity = "accelerometer_aided"` on a robot with gravity in its plane needs
//!   `estimator.accelerometer.gravity_compensation = true`: the 356A01 is AC-coupled, so without
//!   the compensation the changing gravity projection reaches the fused velocity as an
//!   acceleration bias of several rad/s² and the loop diverges (`config/load3.toml`'s scenario).
//! - On a robot with gravity in its plane the time-multiplexed assist (`force.assist.law =
//!   "multiplexed"`) is refused unless `force.assist.allow_on_gravity_robot = true` (simulation
//!   experiments), and then only with `force.assist.phi = 0`: on vcan-sim's `load3-comanip` the
//!   assisted operator does not beat the human alone (`tests/integration/assist_load3.rs` prints the
//!   figures). The admittance law ([`crate::admittance`]) is accepted there.
//! - The multiplexed assist's estimation loop must be stable with margin in the sampled loop
//!   model ([`crate::loop_model`]), with the acceleration and velocity sources as configured.

use crate::loop_model::{verify, LoopModelInput, LoopReport, EXTRA_DELAY_SAMPLES};
use crate::{AssistLaw, ForceConfig, ForceParamError, ForceParams, VelocitySource};
use hodo_estimation::estimator::EstimatorParams;

impl ForceParams {
    /// Validate `cfg` for the estimation core `est` (its robot model and sample period), with
    /// the rules of this module.
    pub fn for_estimator(
        cfg: &ForceConfig,
        est: &EstimatorParams,
    ) -> Result<Self, ForceParamError> {
        let r = &cfg.robust;
        let a = &cfg.assist;
        let g = est.model.gravity();
        let gravity_in_plane = g[0] != 0.0 || g[1] != 0.0;
        if r.enabled
            && r.velocity == VelocitySource::AccelerometerAided
            && gravity_in_plane
            && !est.gravity_compensation
        {
            return Err(ForceParamError::new(
                "force.robust.velocity",
                "accelerometer_aided needs estimator.accelerometer.gravity_compensation = true on a robot with gravity in its plane (the 356A01 is AC-coupled: the changing gravity projection would bias the velocity)",
            ));
        }
        let multiplexed = a.enabled && a.law == AssistLaw::Multiplexed && gravity_in_plane;
        if multiplexed && !a.allow_on_gravity_robot {
            return Err(ForceParamError::new(
                "force.assist.enabled",
                "the time-multiplexed assist (force.assist.law = \"multiplexed\") is refused on a robot with gravity in its plane: on vcan-sim's load3-comanip the assisted operator does not beat the human alone, with or without a deadband and damping that hold a passive operator's leg (tests/integration/assist_load3.rs prints the figures); use force.assist.law = \"admittance\" there (config/load3-comanip.toml), or set force.assist.allow_on_gravity_robot = true for simulation experiments",
            ));
        }
        if multiplexed && a.phi > 0.0 {
            return Err(ForceParamError::new(
                "force.assist.phi",
                format!("must be 0 on a robot with gravity in its plane, got {}: the amplified estimate is the human's force less the joint friction, and on vcan-sim's load3-comanip a passive operator's leg drifts and the assisted operator does not beat the human alone (tests/integration/assist_load3.rs prints the figures)", a.phi),
            ));
        }
        let fp = Self::from_config(cfg, &est.model, est.dt_s)?;
        if fp.assist.enabled() && fp.admittance.is_none() {
            let rep = fp.assist_loop_report(cfg, est);
            if !rep.margin_ok() {
                return Err(ForceParamError::new(
                    "force.robust",
                    format!("the assist loop model finds the loop {} (largest pole |z| = {:.4} at m = {:.2} kg, task-space inertia {:.2} kg; with {} more samples of command delay |z| = {:.4}, required < 1): with the acceleration and velocity sources as configured ({:?}, {:?}) the estimation loop does not hold the load; acceleration = \"numdiff\" with numdiff_tau_s = 0 and velocity = \"accelerometer_aided\" pass for the default gains (hodo-gateway check-config prints the model)",
                        if rep.stable() { "stable without the required margin" } else { "unstable" },
                        rep.pole_max, rep.worst_at_kg.0, rep.worst_at_kg.1,
                        EXTRA_DELAY_SAMPLES,
                        rep.pole_max_extra_delay, fp.acceleration, fp.velocity),
                ));
            }
        }
        Ok(fp)
    }

    /// The assist loop model ([`crate::loop_model`]) of these parameters, with the estimation
    /// core's output filter (the `hodo` acceleration source) and `cfg`'s task-space inertia
    /// range and command delay.
    pub fn assist_loop_report(&self, cfg: &ForceConfig, est: &EstimatorParams) -> LoopReport {
        let a = &cfg.assist;
        verify(&LoopModelInput::from_params(
            &self.robust,
            self.velocity,
            &self.aided_velocity,
            self.acceleration,
            &self.numdiff,
            &est.output_filter,
            (a.task_inertia_kg[0], a.task_inertia_kg[1]),
            a.command_delay_s,
        ))
    }
}
