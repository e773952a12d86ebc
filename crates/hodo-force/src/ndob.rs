//! Baseline: the nonlinear disturbance observer (NDOB) of Chen, Ballance, Gawthrop & O'Reilly
//! (2000; ref. \[39\] of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance
//! estimation for human–robotic comanipulation" (John Wiley & Sons, 2013)), with a *nominal* load
//! mass — the comparison of Lichiardopol et al., Sec. 5.1.2 (`L = 500·I`, nominal load 30 kg).
//!
//! # Continuous equations
//! Nominal model (robot plus a nominal point-mass load `m_nom` at the end effector):
//! `M̂(q) q̈ + Ĉ(q, q̇) q̇ + ĝ(q) = τ + τ_d`, so the lumped disturbance is
//! `τ_d = M̂ q̈ + Ĉ q̇ + ĝ − τ` (N·m). It contains `Jᵀ F_E` **and** the load-mass error
//! `(m − m_nom) P_M`, hence the mass-dependent bias of the NDOB.
//!
//! `ż = −L z + L (Ĉ q̇ + ĝ − τ − p(q, q̇)) − c Ṁ̂(q, q̇) q̇`,   `τ̂_d = z + p(q, q̇)`
//!
//! with `L = c·I` (`c` = [`NdobParams::gain_per_s`], s⁻¹) and, for this robot,
//! `p(q, q̇) = c·M̂(q) q̇` (c times the generalised momentum), so that `∂p/∂q̇ = L·M̂` as Chen et
//! al. require. Because `p` also depends on `q` (the chain's `M̂` is configuration dependent) the
//! term `−c Ṁ̂ q̇` removes `∂p/∂q · q̇` from `ṗ`; then exactly
//! `d τ̂_d/dt = L (τ_d − τ̂_d)`: a first-order low-pass of the true disturbance with bandwidth
//! `c`, which needs no acceleration measurement. (With `Ṁ = Ĉ + Ĉᵀ` this is the generalised
//! momentum observer; for a configuration-independent `M̂` it reduces to Chen's form verbatim.)
//! The Cartesian estimate is `F̂ = J^{-T} τ̂_d` (least squares for a 2×3 `J`).
//!
//! # Discretisation
//! Forward Euler over one period `dt` (requires `c·dt < 1`, checked):
//! `z_{k+1} = z_k + c·dt·(Ĉ q̇ + ĝ − τ − p − Ṁ̂ q̇ − z)_k`, `τ̂_{d,k} = z_k + p_k`.
//! Euler (rather than the exponential ZOH form) keeps the weight of the momentum difference
//! `p_{k+1} − p_k = c·Δ(M̂ q̇)` equal to the weight `c·dt` of the other terms, so that
//! `τ̂_{d,k+1} = (1 − c dt) τ̂_{d,k} + c·dt·τ_{d,k}` up to `O(dt²)`; the exponential form would
//! weigh them `c dt` vs `1 − e^{−c dt}` and leave a bias proportional to `M̂ q̈` (2.5 % of it
//! at `c dt = 0.05`).
//! Allocation-free and panic-free; non-finite inputs leave the state untouched.

use super::ForceParamError;
use hodo_model::{
    force_from_joint_torque, shared_data, ChainModel, JointVector, LinkFrames, MAX_JOINTS,
};

/// Immutable NDOB parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NdobParams {
    model: ChainModel,
    gain_per_s: f64,
    dt_s: f64,
    cdt: f64,
    min_singular_value_m: f64,
}

impl NdobParams {
    /// `model` the robot (its payload is replaced by `nominal_load_kg`), `gain_per_s = c`.
    pub fn new(
        model: ChainModel,
        nominal_load_kg: f64,
        gain_per_s: f64,
        dt_s: f64,
    ) -> Result<Self, ForceParamError> {
        if !(nominal_load_kg.is_finite() && nominal_load_kg >= 0.0) {
            return Err(ForceParamError::new(
                "force.ndob.nominal_load_kg",
                format!("must be >= 0 and finite, got {nominal_load_kg}"),
            ));
        }
        if !(gain_per_s.is_finite() && gain_per_s > 0.0) {
            return Err(ForceParamError::new(
                "force.ndob.gain_per_s",
                format!("must be positive and finite, got {gain_per_s}"),
            ));
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ForceParamError::new(
                "force.ndob.dt_s",
                format!("must be positive and finite, got {dt_s}"),
            ));
        }
        if gain_per_s * dt_s >= 1.0 {
            return Err(ForceParamError::new(
                "force.ndob.gain_per_s",
                format!(
                    "gain·dt must be < 1 for the Euler update, got {}",
                    gain_per_s * dt_s
                ),
            ));
        }
        Ok(Self {
            model: model.with_payload_kg(nominal_load_kg),
            gain_per_s,
            dt_s,
            cdt: gain_per_s * dt_s,
            min_singular_value_m: super::MIN_SINGULAR_VALUE_M,
        })
    }
    /// A copy whose force is valid only where `σ_min(J) ≥ sv` (m; see
    /// [`force_from_joint_torque`]). Negative or non-finite values are an error.
    pub fn with_min_singular_value_m(mut self, sv: f64) -> Result<Self, ForceParamError> {
        self.min_singular_value_m =
            ForceParamError::non_negative("force.min_singular_value_m", sv)?;
        Ok(self)
    }
    /// The paper's baseline: 2-link arm, nominal 30 kg, `L = 500·I`.
    pub fn paper_2link(dt_s: f64) -> Result<Self, ForceParamError> {
        Self::new(ChainModel::arm_2link_paper2(), 30.0, 500.0, dt_s)
    }
    /// Observer gain `c` (s⁻¹).
    pub fn gain_per_s(&self) -> f64 {
        self.gain_per_s
    }
}

/// Output of one NDOB step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NdobOutput {
    /// Whether the step was computed.
    pub valid: bool,
    /// Disturbance torque estimate `τ̂_d` (N·m).
    pub disturbance_nm: JointVector,
    /// `J^{-T} τ̂_d` (N); valid only with `force_valid`.
    pub force_n: [f64; 2],
    /// Whether `force_n` is valid (`σ_min(J)` at least the configured minimum).
    pub force_valid: bool,
}

/// NDOB state `z`. Reset = [`NdobState::new`] (null initial estimate: `z = −p(q₀, q̇₀)` is set on
/// the first step so that `τ̂_d = 0` there).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NdobState {
    z: Option<JointVector>,
}

impl NdobState {
    /// Fresh state.
    pub fn new(_p: &NdobParams) -> Self {
        Self { z: None }
    }

    /// One step with measured `q`, `q̇` and the applied joint torque `τ` (N·m).
    pub fn step(
        &mut self,
        p: &NdobParams,
        q: &JointVector,
        dq: &JointVector,
        tau_nm: &JointVector,
    ) -> NdobOutput {
        self.step_with_model(p, &p.model, q, dq, tau_nm, None)
    }

    /// [`Self::step`] with the link frames of this cycle's `q` when the caller has them (the
    /// gateway's estimator computed them): the model is then evaluated without trigonometry.
    /// Frames of another configuration or of other link lengths are not used.
    pub fn step_with_frames(
        &mut self,
        p: &NdobParams,
        q: &JointVector,
        dq: &JointVector,
        tau_nm: &JointVector,
        frames: Option<&LinkFrames>,
    ) -> NdobOutput {
        self.step_with_model(p, &p.model, q, dq, tau_nm, frames)
    }

    /// Add `delta_nm` (N·m) to the estimate `τ̂_d` (to `z`; nothing before the first step).
    pub fn shift(&mut self, delta_nm: &JointVector) {
        if let Some(z) = self.z.as_mut() {
            *z += delta_nm;
        }
    }

    /// [`Self::step`] on the model `m` in place of `p`'s (its gain and singular-value bound
    /// kept): the observer of [`super::admittance`], whose load is calibrated at run time. When
    /// the model changes between steps, [`Self::shift`] the state by the change of the model's
    /// torque so that the estimate does not jump.
    pub(crate) fn step_with_model(
        &mut self,
        p: &NdobParams,
        m: &ChainModel,
        q: &JointVector,
        dq: &JointVector,
        tau_nm: &JointVector,
        frames: Option<&LinkFrames>,
    ) -> NdobOutput {
        let n = m.joints();
        let mut qq = JointVector::zeros();
        let mut dd = JointVector::zeros();
        let mut tt = JointVector::zeros();
        for i in 0..n {
            qq[i] = q[i];
            dd[i] = dq[i];
            tt[i] = tau_nm[i];
        }
        if !(qq
            .iter()
            .chain(dd.iter())
            .chain(tt.iter())
            .all(|x| x.is_finite()))
        {
            return NdobOutput::default();
        }
        let d = shared_data(m, &qq, frames);
        let c = p.gain_per_s;
        let mut pvec = d.mass_matrix() * dd * c;
        for k in n..MAX_JOINTS {
            pvec[k] = 0.0;
        }
        let z = self.z.unwrap_or(-pvec);
        let dist = z + pvec;
        let (cor, m_dot) = (d.coriolis(&dd), d.mass_matrix_dot(&dd));
        let bracket = cor * dd + d.gravity_torque() - tt - pvec - m_dot * dd;
        let z_next = z + (bracket - z) * p.cdt;
        if !(z_next.iter().chain(dist.iter()).all(|x| x.is_finite())) {
            return NdobOutput::default();
        }
        self.z = Some(z_next);
        let (force_n, force_valid) =
            match force_from_joint_torque(d.jacobian(), &dist, p.min_singular_value_m) {
                Some(f) => (f, true),
                None => ([0.0; 2], false),
            };
        NdobOutput {
            valid: true,
            disturbance_nm: dist,
            force_n,
            force_valid,
        }
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    /// With the exact model (nominal = true mass) and a constant external force, the NDOB
    /// converges to `Jᵀ F` as a first-order lag of rate c.
    #[test]
    fn converges_to_constant_force_with_exact_mass() {
        let dt = 1e-4;
        let plant = ChainModel::arm_2link_paper2().with_payload_kg(20.0);
        let p = NdobParams::new(ChainModel::arm_2link_paper2(), 20.0, 200.0, dt).expect("valid");
        let mut s = NdobState::new(&p);
        let mut q = JointVector::new(0.4, 1.2, 0.0);
        let mut dq = JointVector::zeros();
        let f = nalgebra::Vector2::new(3.0, -2.0);
        let mut last = NdobOutput::default();
        for _ in 0..5000 {
            let tau = JointVector::zeros();
            last = s.step(&p, &q, &dq, &tau);
            // semi-implicit Euler plant
            let ext = plant.jacobian(&q).transpose() * f;
            let ddq = plant
                .forward_dynamics(&q, &dq, &(tau + ext), false)
                .expect("finite");
            dq += ddq * dt;
            q += dq * dt;
        }
        assert!(last.valid && last.force_valid);
        assert!(
            (last.force_n[0] - 3.0).abs() < 0.05 && (last.force_n[1] + 2.0).abs() < 0.05,
            "{:?}",
            last.force_n
        );
    }

    /// On the vertical rehabilitation robot, held still against its (nominal) weight and an
    /// external force `F` (`τ = ĝ(q) − Jᵀ F`), the disturbance is `τ_d = ĝ − τ = Jᵀ F` and
    /// the NDOB's force converges to `F` (cargo-mutants: `Ĉ q̇ + ĝ` as `Ĉ q̇ − ĝ` passed, the
    /// other tests' arm having no gravity).
    #[test]
    fn holds_the_weight_and_finds_the_force_with_gravity_in_the_plane() {
        let dt = 1e-3;
        let m_nom = 4.0;
        let robot = ChainModel::rehab_3link();
        let p = NdobParams::new(robot, m_nom, 100.0, dt).expect("valid");
        let nominal = robot.with_payload_kg(m_nom);
        let q = JointVector::new(-0.6, 0.9, 0.4);
        let dq = JointVector::zeros();
        let f = nalgebra::Vector2::new(12.0, -7.0);
        let tau = nominal.gravity_torque(&q) - nominal.jacobian(&q).transpose() * f;
        assert!(
            nominal.gravity_torque(&q).norm() > 10.0,
            "gravity matters here"
        );
        let mut s = NdobState::new(&p);
        let mut last = NdobOutput::default();
        for _ in 0..2000 {
            last = s.step(&p, &q, &dq, &tau);
        }
        assert!(last.valid && last.force_valid);
        assert!(
            (last.force_n[0] - f[0]).abs() < 1e-6 && (last.force_n[1] - f[1]).abs() < 1e-6,
            "{:?} vs {f:?}",
            last.force_n
        );
    }

    /// The observer starts from the momentum it first sees (`z_0 = −c M(q) q̇`), so a chain
    /// already moving at the first sample, with no external torque, shows no disturbance
    /// then: the first output is `z_0 + c M q̇ = 0`, not a step of `2 c M q̇` (cargo-mutants:
    /// `z_0 = +c M q̇` passed, every other test starting at rest).
    #[test]
    fn a_chain_moving_at_the_first_sample_shows_no_disturbance() {
        let p = NdobParams::new(ChainModel::arm_2link_paper2(), 20.0, 200.0, 1e-3).expect("valid");
        let q = JointVector::new(0.4, 1.2, 0.0);
        let dq = JointVector::new(0.8, -0.5, 0.0);
        let mut s = NdobState::new(&p);
        let first = s.step(&p, &q, &dq, &JointVector::zeros());
        assert!(first.valid, "{first:?}");
        assert!(
            first.disturbance_nm.iter().all(|t| t.abs() < 1e-12),
            "{:?}",
            first.disturbance_nm
        );
    }

    /// Near a singular pose (arm stretched: `σ_min(J)` below a millimetre, the default is 20 mm) the
    /// disturbance torque is still estimated but its force is invalid: `J^{-T}` would amplify
    /// it by `1/σ_min`. A threshold of 0 accepts the pose; a negative one is refused.
    #[test]
    fn force_is_invalid_near_a_singular_pose() {
        let p = NdobParams::new(ChainModel::arm_2link_paper2(), 20.0, 200.0, 1e-4).expect("valid");
        let q = JointVector::new(0.4, 1e-3, 0.0);
        let (dq, tau) = (JointVector::zeros(), JointVector::new(1.0, 0.5, 0.0));
        let mut s = NdobState::new(&p);
        let mut last = NdobOutput::default();
        for _ in 0..3 {
            last = s.step(&p, &q, &dq, &tau);
        }
        assert!(last.valid && !last.force_valid, "{last:?}");
        let p0 = p.with_min_singular_value_m(0.0).expect("valid");
        let mut s = NdobState::new(&p0);
        for _ in 0..3 {
            last = s.step(&p0, &q, &dq, &tau);
        }
        assert!(last.valid && last.force_valid, "{last:?}");
        assert!(p.with_min_singular_value_m(-1e-3).is_err());
        assert!(p.with_min_singular_value_m(f64::NAN).is_err());
    }
}
