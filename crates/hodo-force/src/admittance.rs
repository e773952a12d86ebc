//! Admittance assist (`force.assist.law = "admittance"`): the leg follows a virtual
//! mass–damper driven by the human's force, which a momentum observer estimates. This is
//! **not** the law of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust disturbance estimation
//! for human–robotic comanipulation" (John Wiley & Sons, 2013) (Sec. 4, [`super::assist`]): it is
//! the gateway's design for a robot with gravity in its plane, where the time-multiplexed law does
//! not beat the human alone (measurements in [`super::assist`], "What limits it").
//!
//! # Why a different law
//! Lichiardopol et al.'s estimator is an estimation *controller*: its force is valid only while its
//! own torque holds the load, so half of each cycle holds the leg against the human, and the
//! estimate frozen for the other half carries the switch transient and the joint friction, at rest
//! a bias as large as the force the human alone ends with. Here the estimate is a disturbance
//! observer's, valid whatever the command, so the robot is position-controlled all the time: a
//! passive operator's leg is held by a position loop (a bias below the deadband moves nothing), and
//! a pushing one moves a reference whose friction the gateway knows because it commands the motion.
//!
//! # Observer (N·m, N)
//! The momentum observer of [`super::ndob`] (`τ̂̇_d = c (τ_d − τ̂_d)`, Euler, `c` =
//! `observer_gain_per_s`) on the robot model with the load `m̂` at the end effector and the
//! identified joint friction (the config's link friction):
//!
//! `τ_d = M̂(q) q̈ + Ĉ(q, q̇) q̇ + ĝ(q; m̂) + f̂(v) − τ_a = Jᵀ F_H + (model errors)`,
//! `f̂(v) = b ⊙ v + f_c ⊙ v/(|v| + ε)`  (ε = `friction_smoothing_rad_s`),
//!
//! with `v = q̇` the measured joint velocity (the configured source, accelerometer-aided on
//! `load3-comanip`). `F̂_H = J^{-T} τ̂_d` (least squares, N, base frame; invalid near a
//! singular pose) is the human's force: the load's weight and inertia are in the model, the
//! friction too. The applied torque `τ_a` (N·m) is, by `torque_source`:
//! - `commanded` (default): the previous command through a first-order model of the drive,
//!   `τ_{a,k} = τ_{a,k−1} + α (τ_{cmd,k−1} − τ_{a,k−1})`, `α = 1 − e^{−2π f_d dt}`
//!   (`f_d = drive_bandwidth_hz`). The command is smooth (no phases), so the model's error is
//!   a transient of fast pushes only. On vcan-sim's `load3-comanip` the estimate at rest has a
//!   standard deviation of about 0.5 N (x) and 0.2 N (y) with it;
//! - `measured`: the series-elastic joints' torque. With `load3`'s stiff springs one encoder
//!   count is 2.4 N·m, and the estimate at rest has a standard deviation of 0.8–1.0 N with
//!   peaks of 2.5–3.5 N even at `c = 20 s⁻¹` (0.9 N without any sensor noise: the
//!   quantisation). For compliant SEAs.
//!
//! # Virtual dynamics (task space, m, m/s)
//! `M_v v̇_r + B_v v_r = s(|F̂_H|) F̂_H`,  `s(f) = max(0, 1 − F_db/f)`  (a soft deadband:
//! continuous, and below `F_db` the reference stops), discretised implicitly in the damping,
//! `v_{r,k+1} = (M_v v_{r,k} + dt s F̂_H)/(M_v + dt B_v)` (stable for every `dt`). The joint
//! reference follows with the minimum-norm joint velocity at the reference pose,
//! `q̇_r = J⁺(q_r) v_r`, `J⁺ = Jᵀ (J Jᵀ)⁻¹` (`q̇_r = 0` near a singular pose), `q_r += dt q̇_r`,
//! `q̈_r = Δq̇_r/dt`. The tracking error `q_r − q` is clamped to `±max_tracking_error_rad`
//! (the reference waits for a leg that cannot follow: torque limit, an obstacle).
//!
//! # Command (N·m)
//! Computed torque on the model with the load:
//! `τ = M̂(q) (q̈_r + ω² (q_r − q) + 2ζω (q̇_r − q̇)) + Ĉ(q_r, q̇_r) q̇_r + ĝ(q; m̂) + f̂(q̇_r)`
//! (`ω = 2π·bandwidth_hz`, `ζ = damping_ratio`), then the torque and
//! rate limits and the safety logic of [`super::assist`] (enable, timeout, validity).
//!
//! # Position-loop check
//! Validation refuses gains whose loop [`position_loop_pole_max`] finds unstable: per joint and
//! unit inertia, the drive a first-order lag at `drive_bandwidth_hz`, the backward-difference
//! velocity, the command acting [`POSITION_LOOP_DELAY_SAMPLES`] = 2 samples after it is
//! computed (one as it runs, one as the margin) and the model's inertia 0.5–2 times the
//! plant's ([`INERTIA_RATIOS`]). Default 5 Hz with a 60 Hz drive: |z| = 0.983; 15 Hz is
//! refused (1.019). A unit test checks the verdict against the law on a rigid plant (45 Hz
//! settles, 57 Hz diverges, with one sample of delay and no inertia error). It does not model
//! the loop through the human and the virtual dynamics.
//!
//! # The load's weight
//! For the first `force.assist.weight_calibration_s` after each activation (operator passive,
//! as Lichiardopol et al.'s Assumption 2 asks of the load) the model has the `nominal_load_kg`, the
//! reference is the pose at activation, and the observer's estimate is fed back, `τ −= τ̂_d`,
//! so the leg is held against its weight (the position loop brings it back from the sag or
//! lift of the nominal load's error). [`super::weight`] takes `m̂` from the external force
//! `J^{-T} τ̂_d + m_nom g` over the second half (the observer's friction is that of the
//! measured motion, so the leg's return through the friction does not read as weight). Then
//! `m̂` replaces the nominal load in the model and the observer's state is shifted by the
//! model's change (`ĝ` and the momentum `c M̂ q̇`), so that the human-force estimate starts at
//! the residual instead of `(m̂ − m_nom) g`. The command reports `Phase = 0` (estimation) while
//! calibrating and `1` once assisting. On `load3-comanip` the leg moves by 0.2–1.7 mm while
//! calibrating (seeds 1–12). `config/load3-comanip.toml` takes a 0.45 s window (the operator
//! starts at 0.5 s): with 0.2 s the leg still moves in the second half and the mass error reaches
//! 0.24 kg. The reference while calibrating is the pose at activation, not the measured pose:
//! with the measured pose the loop only damps, which gives a more accurate `m̂` but lets the leg
//! wander by up to 4.5 mm with the aided velocity's low-frequency error.
//!
//! # Measured on `load3-comanip` (`tests/integration/assist_load3.rs`, `config/load3-comanip.toml`)
//! The `admittance_*` tests print these (`cargo test --test integration assist_load3:: -- --nocapture
//! admittance`). Passive operator: the leg drifts by 0.13–0.68 mm over 2 s once assisting and
//! 0.2–1.7 mm while the weight calibrates (seeds 1–12; the tests' limit is 5 mm). Pushing
//! operator: final error 1.9–3.2 mm, out of saturation after 36 ms, against 7.08 mm and 42 ms
//! for the human alone (seeds 1–12). With the encoder velocity instead of the accelerometer-aided one (seeds
//! 1–3): passive drift 0.15–0.84 mm, final error 2.9–3.2 mm, 36 ms.
//!
//! **Sensitivity** (seeds 1–6, one parameter of `config/load3-comanip.toml` changed from the
//! defaults at a time, then the same tests; largest passive drift including the calibration /
//! final error / time to leave saturation):
//!
//! | change | passive | final error | saturation |
//! |---|---|---|---|
//! | defaults (`F_db` 1 N, `B_v` 50, `M_v` 3, `c` 50, 5 Hz) | 1.2 mm | 1.9–3.2 mm | 36 ms |
//! | `F_db` = 0.7 / 1.5 / 2 N | 1.3 / 1.2 / 1.2 mm | 0.7–2.0 / 3.8–5.0 / 5.7–6.9 mm | 36 ms |
//! | `B_v` = 25 / 100 / 200 N·s/m | 1.3 / 1.2 / 1.2 mm | 0.2–2.2 / 4.4–5.1 / **9.2–9.9** mm | 36–38 ms |
//! | `M_v` = 1.5 / 6 kg | 1.2 mm | 3.0–3.7 / 1.6–3.2 mm | 34 / 40 ms |
//! | `c` = 25 / 100 s⁻¹ | 1.3 / 1.1 mm | 1.5–3.7 / 2.5–3.2 mm | 39 / 35 ms |
//! | loop 3 / 8 Hz | 1.5 / 0.8 mm | 1.4–2.6 / 1.9–3.1 mm | 36 ms |
//! | drive modelled at 40 / 100 Hz (the plant's: 60) | 1.2 mm | 2.1–3.1 / 1.7–3.3 mm | 36 ms |
//! | calibration 0.3 s | 1.2 mm | 1.0–4.0 mm | 36 ms |
//!
//! The final error grows with `F_db` (the reference stops where the operator's force has
//! fallen to it) and with `B_v` (the approach slows); the passive hold does not depend on
//! either: the position loop holds the leg. The observer's friction is that of the measured
//! velocity, not of the reference `q̇_r`: near the set point, where the leg creeps, its friction
//! is not that of the reference, and an observer on `f̂(q̇_r)` is off by several N (final error
//! 4.3–5.3 mm, although its estimate at rest is quieter, a standard deviation of 0.13–0.29 N
//! without sensor noise). The measured torque (`torque_source = "measured"`) is noisier, above.
//!
//! # What it does not do
//! It does not estimate the load's mass continuously (a load that changes needs a new
//! activation); it needs the joint friction identified (or the human feels it), and with
//! `torque_source = "commanded"` a drive whose torque follows the command with the configured
//! bandwidth. Allocation-free and panic-free.

use nalgebra::Vector2;

use super::{ForceParamError, NdobParams, NdobState};
use hodo_model::{well_conditioned, ChainModel, JointVector, MAX_JOINTS};

/// `[force.assist.admittance]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdmittanceConfig {
    /// Virtual mass `M_v` (kg).
    pub virtual_mass_kg: f64,
    /// Virtual damping `B_v` (N·s/m).
    pub virtual_damping_n_s_per_m: f64,
    /// Soft deadband `F_db` on the human-force estimate (N).
    pub deadband_n: f64,
    /// Observer gain `c` (s⁻¹).
    pub observer_gain_per_s: f64,
    /// Position-loop bandwidth `ω/2π` (Hz).
    pub bandwidth_hz: f64,
    /// Position-loop damping ratio `ζ`.
    pub damping_ratio: f64,
    /// Smoothing velocity `ε` of the modelled Coulomb friction's sign (rad/s).
    pub friction_smoothing_rad_s: f64,
    /// Largest tracking error `|q_r − q|` per joint (rad).
    pub max_tracking_error_rad: f64,
    /// The load in the model while the weight calibrates (kg): the observer's nominal model
    /// and the position loop's inertia, before `m̂` is known.
    pub nominal_load_kg: f64,
    /// The observer's torque: `measured` (the series-elastic joints) or `commanded` (the
    /// gateway's own command through a first-order model of the drive).
    pub torque_source: TorqueSource,
    /// The drive's torque bandwidth for `torque_source = "commanded"` (Hz).
    pub drive_bandwidth_hz: f64,
}

/// `force.assist.admittance.torque_source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TorqueSource {
    /// The series-elastic joints' torque (Hooke's law on the two encoders).
    Measured,
    /// The previous command through the drive model.
    #[default]
    Commanded,
}

impl Default for AdmittanceConfig {
    fn default() -> Self {
        Self {
            virtual_mass_kg: 3.0,
            virtual_damping_n_s_per_m: 50.0,
            deadband_n: 1.0,
            observer_gain_per_s: 50.0,
            bandwidth_hz: 5.0,
            damping_ratio: 1.0,
            friction_smoothing_rad_s: 0.01,
            max_tracking_error_rad: 0.05,
            nominal_load_kg: 9.0,
            torque_source: TorqueSource::Commanded,
            drive_bandwidth_hz: 60.0,
        }
    }
}

/// Immutable admittance parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmittanceParams {
    model: ChainModel,
    observer: NdobParams,
    mass_kg: f64,
    damping_n_s_per_m: f64,
    deadband_n: f64,
    kp_per_s2: f64,
    kd_per_s: f64,
    eps_rad_s: f64,
    max_error_rad: f64,
    nominal_load_kg: f64,
    torque_source: TorqueSource,
    drive_hz: f64,
    drive_alpha: f64,
    dt_s: f64,
    min_singular_value_m: f64,
}

fn positive(path: &str, v: f64) -> Result<f64, ForceParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ForceParamError::new(
            path,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

impl AdmittanceParams {
    /// Validate `c` for the robot `model` (without load; its link friction is the identified
    /// friction `f̂`) at the period `dt_s`.
    pub fn from_config(
        c: &AdmittanceConfig,
        model: &ChainModel,
        dt_s: f64,
        min_singular_value_m: f64,
    ) -> Result<Self, ForceParamError> {
        const P: &str = "force.assist.admittance.";
        let mass_kg = positive(&format!("{P}virtual_mass_kg"), c.virtual_mass_kg)?;
        let damping = ForceParamError::non_negative(
            &format!("{P}virtual_damping_n_s_per_m"),
            c.virtual_damping_n_s_per_m,
        )?;
        let deadband_n = ForceParamError::non_negative(&format!("{P}deadband_n"), c.deadband_n)?;
        let bw = positive(&format!("{P}bandwidth_hz"), c.bandwidth_hz)?;
        let zeta = positive(&format!("{P}damping_ratio"), c.damping_ratio)?;
        let eps_rad_s = positive(
            &format!("{P}friction_smoothing_rad_s"),
            c.friction_smoothing_rad_s,
        )?;
        let max_error_rad = positive(
            &format!("{P}max_tracking_error_rad"),
            c.max_tracking_error_rad,
        )?;
        let nominal_load_kg =
            ForceParamError::non_negative(&format!("{P}nominal_load_kg"), c.nominal_load_kg)?;
        let drive_hz = positive(&format!("{P}drive_bandwidth_hz"), c.drive_bandwidth_hz)?;
        let w = core::f64::consts::TAU * bw;
        let observer =
            NdobParams::new(model.with_payload_kg(0.0), 0.0, c.observer_gain_per_s, dt_s)
                .map_err(|e| {
                    ForceParamError::new(
                        format!("{P}observer_gain_per_s"),
                        e.what.replace("gain·dt", "observer_gain_per_s·dt"),
                    )
                })?
                .with_min_singular_value_m(min_singular_value_m)?;
        let p = Self {
            model: model.with_payload_kg(0.0),
            observer,
            mass_kg,
            damping_n_s_per_m: damping,
            deadband_n,
            kp_per_s2: w * w,
            kd_per_s: 2.0 * zeta * w,
            eps_rad_s,
            max_error_rad,
            nominal_load_kg,
            torque_source: c.torque_source,
            drive_hz,
            drive_alpha: 1.0 - (-core::f64::consts::TAU * drive_hz * dt_s).exp(),
            dt_s,
            min_singular_value_m,
        };
        let z = p.position_loop_pole_max(POSITION_LOOP_DELAY_SAMPLES);
        if !(z < 1.0) {
            return Err(ForceParamError::new(
                format!("{P}bandwidth_hz"),
                format!(
                    "the position loop model finds the loop unstable (largest pole |z| = {z:.4}, required < 1) at {bw} Hz, zeta = {zeta} with the drive at {drive_hz} Hz, {POSITION_LOOP_DELAY_SAMPLES} samples of command delay and the model's inertia 0.5-2 times the plant's: lower bandwidth_hz (5 Hz passes with a 60 Hz drive)"
                ),
            ));
        }
        Ok(p)
    }

    /// The modelled friction `f̂(v)` (N·m) at joint velocity `v` (rad/s).
    pub fn friction_nm(&self, v: &JointVector) -> JointVector {
        let mut f = JointVector::zeros();
        for (i, l) in self.model.links().iter().enumerate().take(MAX_JOINTS) {
            f[i] = l.viscous_nms * v[i] + l.coulomb_nm * v[i] / (v[i].abs() + self.eps_rad_s);
        }
        f
    }

    /// Soft-deadband scale `s(f) = max(0, 1 − F_db/f)` of a force of magnitude `f` (N).
    pub fn deadband_scale(&self, f: f64) -> f64 {
        if f > self.deadband_n {
            1.0 - self.deadband_n / f
        } else {
            0.0
        }
    }

    /// The position loop's largest pole modulus ([`position_loop_pole_max`]) with this
    /// parameter set's gains and drive bandwidth, over the inertia errors of
    /// [`INERTIA_RATIOS`], for a command delay of `delay_samples`.
    pub fn position_loop_pole_max(&self, delay_samples: usize) -> f64 {
        INERTIA_RATIOS
            .iter()
            .map(|&r| {
                position_loop_pole_max(
                    self.kp_per_s2 * r,
                    self.kd_per_s * r,
                    self.drive_hz,
                    self.dt_s,
                    delay_samples,
                )
            })
            .fold(0.0, f64::max)
    }
}

/// The model-to-plant inertia ratios `M̂/M` the position-loop check covers: the computed
/// torque's gains are per unit of the *model's* inertia, so an inertia error scales them.
/// 0.5–2: the calibrated load is within a few percent (`load3-comanip`), but the links' and
/// the leg's inertia about the joints are not identified as well as the mass.
pub const INERTIA_RATIOS: [f64; 3] = [0.5, 1.0, 2.0];

/// The position loop's command delay in the validation (samples): the command of a cycle acts
/// from the next sample on (one sample), and one sample more as the stated margin (the cycle's
/// bounded wait and the command's bus time).
pub const POSITION_LOOP_DELAY_SAMPLES: usize = 2;

/// Largest pole modulus of one joint's position loop per unit inertia, as it runs: the plant
/// `q̈ = u_a` (after the computed torque), the drive a first-order lag
/// `u̇_a = ω_d (u − u_a)` (`ω_d = 2π drive_hz`), the command `u_k = −kp q_k − kd v_k` with the
/// backward-difference velocity `v_k = (q_k − q_{k−1})/dt` (the half-sample lag of the encoder
/// velocity; the aided velocity has less), held over a sample (ZOH) and acting `delay_samples`
/// (≥ 1) samples after it is computed. Exact discretisation of the continuous part (matrix
/// exponential). Runs at start-up (may allocate). Infinite when an input is not finite,
/// `dt_s` is 0 (the transition matrix is then not finite), or the drive bandwidth makes the
/// continuous part's norm exceed what the exponential can take ([`crate::lmi::EXP_NORM_MAX`]).
pub fn position_loop_pole_max(
    kp_per_s2: f64,
    kd_per_s: f64,
    drive_hz: f64,
    dt_s: f64,
    delay_samples: usize,
) -> f64 {
    use nalgebra::{DMatrix, Matrix4};
    let wd = core::f64::consts::TAU * drive_hz;
    // Continuous [q, v, u_a] with the held command as a fourth, constant state.
    let c = Matrix4::new(
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, -wd, wd, //
        0.0, 0.0, 0.0, 0.0,
    ) * dt_s;
    // A drive bandwidth so high that `exp` is not computable (it would not return).
    let Some(e) = crate::lmi::checked_exp(&DMatrix::from_column_slice(4, 4, c.as_slice())) else {
        return f64::INFINITY;
    };
    let e = Matrix4::from_column_slice(e.as_slice());
    let d = delay_samples.max(1);
    // State: q, v, u_a, q_prev, and the commands not yet acting u_{k-1}, …, u_{k-d}.
    let n = 4 + d;
    let mut a = DMatrix::<f64>::zeros(n, n);
    for col in 0..n {
        let mut x = vec![0.0; n];
        x[col] = 1.0;
        let (q, v, ua, q_prev) = (x[0], x[1], x[2], x[3]);
        let u_new = -kp_per_s2 * q - kd_per_s * (q - q_prev) / dt_s;
        let acting = x[3 + d];
        let y = e * nalgebra::Vector4::new(q, v, ua, acting);
        let mut out = vec![0.0; n];
        out[0] = y[0];
        out[1] = y[1];
        out[2] = y[2];
        out[3] = q;
        out[4] = u_new;
        out[5..4 + d].copy_from_slice(&x[4..3 + d]);
        for r in 0..n {
            a[(r, col)] = out[r];
        }
    }
    super::lmi::finite_eigenvalues(&a).map_or(f64::INFINITY, |ev| {
        ev.iter().map(|z| z.norm()).fold(0.0, f64::max)
    })
}

/// What the pipeline passes in each active step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdmittanceInput {
    /// Link angles (rad).
    pub q: JointVector,
    /// Joint velocities of the configured source (rad/s).
    pub dq: JointVector,
    /// Measured joint torques (N·m).
    pub torque_nm: JointVector,
    /// The calibrated load (kg), `None` while calibrating.
    pub load_kg: Option<f64>,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdmittanceOutput {
    /// The joint torque to command (N·m), before the assist's limits.
    pub torque_nm: JointVector,
    /// The observer's external force `J^{-T} τ̂_d` (N, base frame): the human's force once
    /// calibrated, the load's weight plus it while calibrating.
    pub force_n: [f64; 2],
    /// `force_n` is valid (away from a singular pose, finite).
    pub force_valid: bool,
    /// The step was computed (finite inputs and outputs).
    pub valid: bool,
}

/// Per-activation state. Reset = [`AdmittanceState::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AdmittanceState {
    observer: NdobState,
    q_ref: Option<JointVector>,
    dq_ref: JointVector,
    v_ref: [f64; 2],
    load_kg: Option<f64>,
    last_tau: Option<JointVector>,
    drive_tau: JointVector,
}

impl AdmittanceState {
    /// Fresh state: no reference (the first step takes the measured pose), observer at zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// One cycle (module docs). Non-finite inputs give `valid = false` and leave the state.
    pub fn step(&mut self, p: &AdmittanceParams, input: &AdmittanceInput) -> AdmittanceOutput {
        let (q, dq) = (input.q, input.dq);
        if !(q.iter().chain(dq.iter()).chain(input.torque_nm.iter())).all(|x| x.is_finite()) {
            return AdmittanceOutput::default();
        }
        let n = p.model.joints();
        // The load enters the model once calibrated; the observer's estimate is shifted by
        // the model's change so that it does not jump.
        if let (None, Some(m)) = (self.load_kg, input.load_kg) {
            let (from, to) = (
                p.model.with_payload_kg(p.nominal_load_kg),
                p.model.with_payload_kg(m),
            );
            let dg = to.gravity_torque(&q) - from.gravity_torque(&q);
            let dp = (to.mass_matrix(&q) - from.mass_matrix(&q)) * dq * p.observer.gain_per_s();
            self.observer.shift(&(dg - dp));
            self.load_kg = Some(m);
        }
        let load = self.load_kg.unwrap_or(p.nominal_load_kg);
        let model = p.model.with_payload_kg(load);
        let q_ref_prev = self.q_ref.unwrap_or(q);
        // The torque acting on the links: measured, or the previous command through the
        // drive model.
        let applied = match (p.torque_source, self.last_tau) {
            (TorqueSource::Measured, _) => input.torque_nm,
            (TorqueSource::Commanded, None) => {
                self.drive_tau = input.torque_nm;
                input.torque_nm
            }
            (TorqueSource::Commanded, Some(t)) => {
                self.drive_tau += (t - self.drive_tau) * p.drive_alpha;
                self.drive_tau
            }
        };
        // The friction of the measured motion (the configured velocity source).
        let tau_obs = applied - p.friction_nm(&dq);
        let obs = self
            .observer
            .step_with_model(&p.observer, &model, &q, &dq, &tau_obs, None);
        let calibrating = self.load_kg.is_none();
        // Virtual dynamics, driven by the human-force estimate once calibrated.
        let f_in = if !calibrating && obs.force_valid {
            let s = p.deadband_scale(obs.force_n[0].hypot(obs.force_n[1]));
            [s * obs.force_n[0], s * obs.force_n[1]]
        } else {
            [0.0; 2]
        };
        let den = p.mass_kg + p.dt_s * p.damping_n_s_per_m;
        for i in 0..2 {
            self.v_ref[i] = (p.mass_kg * self.v_ref[i] + p.dt_s * f_in[i]) / den;
        }
        let jr = model.jacobian(&q_ref_prev);
        let a = jr * jr.transpose();
        let dq_ref = match a.try_inverse() {
            Some(ai) if well_conditioned(&jr, p.min_singular_value_m) => {
                jr.transpose() * (ai * Vector2::new(self.v_ref[0], self.v_ref[1]))
            }
            _ => {
                self.v_ref = [0.0; 2];
                JointVector::zeros()
            }
        };
        let mut q_ref = q_ref_prev + dq_ref * p.dt_s;
        for i in 0..n {
            q_ref[i] = q[i] + (q_ref[i] - q[i]).clamp(-p.max_error_rad, p.max_error_rad);
        }
        let ddq_ref = (dq_ref - self.dq_ref) / p.dt_s;
        let pd = ddq_ref + (q_ref - q) * p.kp_per_s2 + (dq_ref - dq) * p.kd_per_s;
        let mut tau = model.mass_matrix(&q) * pd
            + model.coriolis(&q_ref, &dq_ref) * dq_ref
            + model.gravity_torque(&q)
            + p.friction_nm(&dq_ref);
        if calibrating && obs.valid {
            tau -= obs.disturbance_nm;
        }
        for k in n..MAX_JOINTS {
            tau[k] = 0.0;
        }
        if !tau.iter().all(|x| x.is_finite()) {
            *self = Self::new();
            return AdmittanceOutput::default();
        }
        self.q_ref = Some(q_ref);
        self.last_tau = Some(tau);
        self.dq_ref = dq_ref;
        let g = model.gravity();
        let force_n = if calibrating {
            [obs.force_n[0] + load * g[0], obs.force_n[1] + load * g[1]]
        } else {
            obs.force_n
        };
        AdmittanceOutput {
            torque_nm: tau,
            force_n,
            force_valid: obs.valid && obs.force_valid,
            valid: obs.valid,
        }
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests;
