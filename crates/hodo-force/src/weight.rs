//! The load's weight for the assist mode on a robot with gravity in its plane: measured while
//! the operator is passive, then held by a gravity term, so that the amplification phase
//! amplifies the human's force only.
//!
//! # Why
//! With [`super::LoadGravity::InEstimate`] the robust estimator holds the load and its
//! estimate converges to `F̂_E → u = F_E + m g_vec` (N, base frame; `g_vec` the model's
//! gravity, `(0, −g)` on the rehabilitation robot). The amplification phase applies
//! `Ψ Jᵀ F̂_E`: without a separation of the weight the robot would drive the load *down* with
//! `Ψ m g` on top of amplifying the human (on the horizontal arm `g_vec = 0` and both agree).
//!
//! # Design (per activation of the assist)
//! 1. **Calibration** (`force.assist.weight_calibration_s = T_w`, 0.2 s by default): the first
//!    `T_w` after every activation is one long estimation phase (no amplification, the
//!    `Phase` bit stays 0). The operator is asked to be passive (the therapist enables the
//!    assist with the patient's leg relaxed). The estimator holds the load; `F̂_E → m g_vec`.
//!    The mass is the projection of the estimate on the gravity direction, averaged over the
//!    second half of the window (the first half lets the loop settle: its time constant
//!    `(m + K_1)/K_0` is 12 ms at 50 kg with the 1 kHz gains, and `T_s` of Sec. 4.4 is within
//!    `T_w/2` for the shipped designs):
//!
//!    `m̂ = mean_{k ∈ [T_w/2, T_w)} (F̂_E,k · g_vec) / |g_vec|²`  (kg).
//!
//!    Only the component along gravity is used: a horizontal force of the operator does not
//!    bias `m̂`; a vertical one does, by `F_E·g_vec/|g_vec|²` (10 N → 1 kg), which is why the
//!    operator must be passive.
//! 2. **Held weight** (every step after the calibration, both phases): the command gets the
//!    gravity term `τ_w = −m̂ Jᵀ(q) g_vec` (N·m), the torque that holds a point mass `m̂` at
//!    the end effector. The estimator then sees `u = F_E + (m − m̂) g_vec ≈ F_E`, and the
//!    amplification applies `Ψ Jᵀ F̂_E ≈ Ψ Jᵀ F_E`: the human's force only. The load's net
//!    force in the amplification phase is `(1 + Ψ)(F_E + (m − m̂) g_vec)`.
//!    The switch is not bumpless on purpose: during the calibration the p = 1 loop lets the
//!    load creep at `m g/K_0` (it is a velocity loop, `F̂_E = K_0 η`, `η` the end-effector
//!    velocity change since the activation); when the gravity term comes in, `u` drops to
//!    `≈ 0` and the loop brings the velocity back to its value at the activation (zero), which
//!    stops the creep. (Shifting `η` by `−m̂ g_vec/K_0` would keep the torque continuous but
//!    keep the creep velocity for good.)
//! 3. The reported interaction force keeps the meaning it has without the assist
//!    (`InEstimate`: the external force including the load's weight): `force_n = F̂_E + m̂
//!    g_vec`.
//!
//! The estimate `m̂` is taken once per activation: the design relies on Assumption 2 of S.
//! Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance estimation for human–robotic
//! comanipulation" (John Wiley & Sons, 2013) (slowly varying mass; the patient's leg does not
//! change its mass) and on a passive operator during `T_w`. A mass error `δm = m − m̂` shows as a
//! creep `|δm| g/K_0` in the estimation phases and as a force `(1 + Ψ) δm g` in the amplification
//! phases.
//!
//! A calibration without a single valid sample keeps the assist in the estimation phase
//! (no amplification, no gravity term) until the next activation. Allocation-free and
//! panic-free.

use nalgebra::Vector2;

use hodo_model::{ChainModel, JointVector};

/// Immutable parameters: the gravity vector and the calibration window in steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadWeightParams {
    gravity: [f64; 2],
    g2: f64,
    calibration_steps: u64,
}

impl LoadWeightParams {
    /// For the gravity vector `gravity` (m/s²) and a window of `calibration_s` at period
    /// `dt_s`. `None` when there is nothing to separate (no gravity in the plane) or the
    /// window is empty; the caller validates `calibration_s`.
    pub fn new(gravity: [f64; 2], calibration_s: f64, dt_s: f64) -> Option<Self> {
        let g2 = gravity[0] * gravity[0] + gravity[1] * gravity[1];
        let steps = (calibration_s / dt_s).round();
        if !(g2 > 0.0 && g2.is_finite() && steps >= 2.0 && steps.is_finite()) {
            return None;
        }
        Some(Self {
            gravity,
            g2,
            calibration_steps: steps as u64,
        })
    }

    /// The calibration window (steps).
    pub fn calibration_steps(&self) -> u64 {
        self.calibration_steps
    }
}

/// Per-activation state. Reset = [`LoadWeight::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadWeight {
    steps: u64,
    sum_kg: f64,
    samples: u64,
    mass_kg: Option<f64>,
}

impl LoadWeight {
    /// Fresh state: calibrating, no mass.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the step about to run is in the calibration window (or the calibration found no
    /// valid sample): no amplification, no gravity term.
    pub fn calibrating(&self, p: &LoadWeightParams) -> bool {
        self.steps < p.calibration_steps || self.mass_kg.is_none()
    }

    /// The held mass `m̂` (kg), once calibrated.
    pub fn mass_kg(&self) -> Option<f64> {
        self.mass_kg
    }

    /// Account for one step of the active assist with the estimator's Cartesian estimate
    /// `force_n` (`valid`: the estimate is a valid, finite force this step).
    pub fn observe(&mut self, p: &LoadWeightParams, force_n: [f64; 2], valid: bool) {
        if self.steps < p.calibration_steps {
            if valid && 2 * self.steps >= p.calibration_steps {
                let m = (force_n[0] * p.gravity[0] + force_n[1] * p.gravity[1]) / p.g2;
                if m.is_finite() {
                    self.sum_kg += m;
                    self.samples += 1;
                }
            }
            self.steps += 1;
            if self.steps == p.calibration_steps && self.samples > 0 {
                let m = self.sum_kg / self.samples as f64;
                self.mass_kg = m.is_finite().then_some(m);
            }
        }
    }

    /// The held weight `m̂ g_vec` (N), zero before the calibration ends.
    pub fn weight_n(&self, p: &LoadWeightParams) -> [f64; 2] {
        let m = self.mass_kg.unwrap_or(0.0);
        [m * p.gravity[0], m * p.gravity[1]]
    }

    /// `force_n` (N) plus the held weight, `F + m̂ g_vec`: the external force including the
    /// load's weight, from a force without it (unchanged before the calibration ends).
    pub fn with_weight_n(&self, p: &LoadWeightParams, force_n: [f64; 2]) -> [f64; 2] {
        let w = self.weight_n(p);
        [force_n[0] + w[0], force_n[1] + w[1]]
    }

    /// The gravity term `τ_w = −m̂ Jᵀ(q) g_vec` (N·m), zero before the calibration ends.
    pub fn torque_nm(
        &self,
        p: &LoadWeightParams,
        model: &ChainModel,
        q: &JointVector,
    ) -> JointVector {
        let w = self.weight_n(p);
        -(model.jacobian(q).transpose() * Vector2::new(w[0], w[1]))
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;
    use hodo_model::STANDARD_GRAVITY;

    #[test]
    fn mass_is_the_mean_gravity_projection_over_the_second_half() {
        let g = [0.0, -STANDARD_GRAVITY];
        let p = LoadWeightParams::new(g, 0.010, 1e-3).expect("gravity in the plane");
        // 10 ms at 1 kHz (cargo-mutants: the getter `→ 1` passed).
        assert_eq!(p.calibration_steps(), 10);
        assert!(LoadWeightParams::new([0.0, 0.0], 0.2, 1e-3).is_none());
        assert!(LoadWeightParams::new(g, 0.0, 1e-3).is_none());
        let mut w = LoadWeight::new();
        for k in 0..10 {
            // No mass until the window is over (cargo-mutants: `window over && samples > 0` as
            // `||` set the running mean from the first second-half sample on).
            assert!(w.calibrating(&p) && w.mass_kg().is_none(), "step {k}");
            // First half: anything (the loop settles); second half: 5 kg and 7 kg, a horizontal
            // force that must not count, and one invalid sample.
            let kg = if k < 5 {
                -1e3
            } else if k % 2 == 0 {
                5.0
            } else {
                7.0
            };
            let fy = -kg * STANDARD_GRAVITY;
            w.observe(&p, [30.0, fy], k != 9);
        }
        // Samples 5..=8: 7, 5, 7, 5 kg (9 invalid) → 6 kg.
        let m = w.mass_kg().expect("calibrated");
        assert!((m - 6.0).abs() < 1e-12, "{m}");
        assert!(!w.calibrating(&p));
        let model = ChainModel::rehab_3link();
        let q = JointVector::new(1.2, -1.6, -0.4);
        let tau = w.torque_nm(&p, &model, &q);
        // τ_w holds 6 kg: Jᵀ (0, 6 g) computed independently of the sign convention above.
        let expect = model.jacobian(&q).transpose() * Vector2::new(0.0, 6.0 * STANDARD_GRAVITY);
        assert!((tau - expect).norm() < 1e-9, "{tau} vs {expect}");
        // Later observations do not move it.
        w.observe(&p, [0.0, -100.0], true);
        assert_eq!(w.mass_kg(), Some(m));
    }

    #[test]
    fn no_valid_sample_keeps_calibrating() {
        let p = LoadWeightParams::new([0.0, -STANDARD_GRAVITY], 0.004, 1e-3).expect("valid");
        let mut w = LoadWeight::new();
        for _ in 0..10 {
            w.observe(&p, [0.0, -50.0], false);
        }
        assert!(w.calibrating(&p) && w.mass_kg().is_none());
        assert_eq!(
            w.torque_nm(&p, &ChainModel::rehab_3link(), &JointVector::zeros()),
            JointVector::zeros()
        );
    }
}
