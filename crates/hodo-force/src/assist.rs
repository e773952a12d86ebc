//! Assist mode: the human–robot comanipulation strategy of S. Lichiardopol, N. van de Wouw, H.
//! Nijmeijer, "Robust disturbance estimation for human–robotic comanipulation" (John Wiley & Sons,
//! 2013), Sec. 4, as a pure state machine with time passed in.
//!
//! # Strategy (eq. 45–49)
//! Each cycle `[kT, (k+1)T)` has an *estimation phase* `[kT, kT + T_0)` in which the robust
//! estimator runs and its own torque `τ_lin + Jᵀ F̂` is applied (`F̂ ≈ −F_H`: the robot holds the
//! load), and an *amplification phase* `[kT + T_0, (k+1)T)` in which the estimate is frozen
//! (eq. 23) and the robot applies `τ_lin + Ψ·Jᵀ F̂_H(kT + T_0)`. With
//! `Ψ = (Φ T + T_0)/(T − T_0)` (eq. 49) the cycle-average robot force is `Φ·F_H`
//! (Φ = 3, T = 10 ms, T_0 = 5 ms → Ψ = 7). The joint-space form `Jᵀ F̂_H` is formed by the
//! estimator from the frozen Cartesian estimate and the current `J` (torque form: the frozen
//! `τ̂_E`).
//!
//! `T_0 = T` (`estimation_s = cycle_s`) is the estimation phase only: the closed-loop
//! estimator of Lichiardopol et al., Sec. 3 (eq. 9 + 13: the robot holds the load with `τ_lin + Jᵀ
//! F̂` and the estimate is the external force), with no amplification (`Φ` must be 0, `Ψ` is 0).
//! That is how `demo --scenario load3` and `tests/integration/force_load3.rs` run the estimator
//! (`config/load3.toml`).
//!
//! # Choosing T, T_0 and K_0 at 1 kHz
//! The paper's example (`K_0 = 1e5`, `T = 10 ms`, `T_0 = 5 ms`) runs at 10 kHz, where the
//! estimator settles in `T_s = 3 ms < T_0`. At the gateway's 1 kHz those numbers do not carry
//! over; three constraints set the design (p = 1):
//! 1. **Estimation loop.** In the estimation phase the robot applies `F̂ = −K_0 η − K_1 η̇`,
//!    a velocity loop around the load with crossover `ω_c ≈ K_0/(m + K_1)`. The sample delay
//!    (≈ 1.5 samples with the zero-order hold) and the drive's torque bandwidth `ω_d` cost
//!    `1.5·dt·ω_c + atan(ω_c/ω_d)` of phase; at the lightest load `ω_c` is largest, so `K_0`
//!    is bounded by `M_min + K_1`. For 10–50 kg, a 60 Hz torque drive and 1 ms:
//!    `K_0 = 3500`, `K_1 = −1` gives `ω_c` = 390 s⁻¹ at 10 kg and, by this first-order
//!    estimate, ≈ 10° of phase margin; `K_0 = 4500` has none and oscillates at the light end
//!    (measured in `tests/integration/sim_comanip.rs`). `K_0 = 3000` is calmer but settles too slowly at
//!    50 kg (item 2): the human force saturates again after the first transient.
//! 2. **T_0 against T_s.** The paper asks `T_0 > T_s`; its bound `T_s = 3·4/ρ` with
//!    `ρ = 2 K_0/(M_max + K_1)` is 84 ms here (`check-config` prints it and "T_0 > T_s: NO"),
//!    and the loop's own time constant gives `3 (m + K_1)/K_0` = 42 ms at 50 kg, 8 ms at 10 kg.
//!    `T_0 = 25 ms` covers the mid range. A phase shorter than `T_s` is not fatal: the chain
//!    resumes where it was frozen, so the estimate keeps converging across cycles (Theorem 4,
//!    which `check-config` also checks, holds: ISS over the cycle), but while it converges
//!    the average assist falls short of `Φ`.
//! 3. **T small against the human.** The amplification phase is a delay of up to `T` in the
//!    human's amplified position loop; at `T = 100 ms` the loop (human spring 1.6 kN/m at high
//!    frequency, gain ×(1 + Φ)) goes unstable (measured with the in-process plant of `crates/hodo-force/tests/assist_comanipulation.rs` at
//!    1 ms). `T = 50 ms` (20 Hz, twenty times the 1 Hz
//!    corner of the emulated operator) works.
//!
//! The acceleration feeding `η̇` should be the plain backward difference (`numdiff_tau_s = 0`):
//! a low-pass there adds its lag to the loop of item 1. The first-order estimate of item 1
//! leaves out the sources' delays, the `τ_lin` feedback over the arm's inertia and the command
//! delay; [`super::loop_model`] has them, and the config validation refuses an assist whose
//! loop it finds unstable (the `hodo` source after the 50 Hz Butterworth is, for every gain
//! tried). On a robot with gravity in its plane the load's weight is separated by
//! [`super::weight`]. For p = 1, `η` is then the
//! end-effector velocity (plus a constant) and the held estimate `K_0 η` carries the velocity
//! noise `K_0 σ_v`, which the amplification multiplies by `Ψ`. The strategy therefore needs
//! gyro-grade velocity (Lichiardopol et al. use 16-bit gyroscopes). The backward difference of the
//! VLX-60 encoders (σ_v ≈ 0.03 rad/s) is not: the assisted loop does not settle (60 mm final
//! error vs 8.6 mm for the human alone). The accelerometer-aided velocity of
//! [`super::velocity`] (`force.robust.velocity = "accelerometer_aided"`, 3 Hz) is:
//! `tests/integration/sim_comanip.rs` reaches 2.0–2.4 mm with the same sensors.
//!
//! # Deadband and damping of the amplification phase (off by default)
//! Two optional terms, both zero by default (then the law above is Lichiardopol et al.'s verbatim,
//! as `tests/integration/sim_comanip.rs` runs it on the horizontal arm). They act in the amplification phase
//! only, on the frozen Cartesian estimate `F̂_E` (N, base frame; after the weight separation of
//! [`super::weight`] it is the human's force plus the residual bias `b`: the mass error and the
//! joint friction booked during the calibration), with `v = J(q) q̇` the end-effector velocity
//! (m/s, from the configured velocity source):
//!
//! `τ_k = τ_lin,k + g(|F̂_E|) Jᵀ F̂_E − D Jᵀ J q̇_k`  (N·m),
//!
//! `g(f) = (1 + Ψ) s(f) − 1`,  `s(f) = max(0, 1 − F_db/f)`  (`F_db = force.assist.deadband_n`, N;
//! `D = force.assist.damping_n_s_per_m`, N·s/m).
//!
//! - **Deadband.** The load's net force in the amplification phase is `F_E − F̂_E + (1 + Ψ)
//!   s F̂_E`: outside the deadband the human's force is amplified by `(1 + Ψ)` less a constant
//!   `(1 + Ψ) F_db` (`g → Ψ` for `|F̂_E| ≫ F_db`); inside it (`s = 0`, `g = −1`) the robot keeps
//!   applying the estimation phase's holding force `−F̂_E`, so a bias `|b| < F_db` is held, not
//!   amplified by `Ψ` and integrated. `g` is continuous at `|F̂_E| = F_db`. `F_db = 0` gives
//!   `g = Ψ`.
//! - **Damping.** The amplification phase has no feedback otherwise; the velocity it adds is
//!   not booked by the estimator (see [`super::robust`]) and the estimation phase keeps it.
//!   `−D v` brakes it with time constant `(m + Λ − Λ)/D = m/D` (`τ_lin` cancels the arm's
//!   inertia `Λ`): 20 ms for the 8 kg leg at `D = 400`.
//! - Loop model: [`super::loop_model`] models the estimation phase's loop, which neither term
//!   changes. The amplification phase with `D` is a velocity loop `m v̇ = −D v` sampled with
//!   the command delay; `D dt/M_min = 0.13` at 1 kHz for 3 kg and `D = 400`, far inside the
//!   stability bound (≈ 1 for a one-sample delay), so it is not modelled there.
//!
//! - `D` acts in every amplification phase, not only inside the deadband: it also damps the
//!   human's amplified loop (the frozen estimate is a sample-and-hold of up to `T` in it, see
//!   item 3 above), which a damping faded out with `s` would leave undamped for large estimates.
//!
//! # On a robot with gravity in its plane
//! `tests/integration/assist_load3.rs` runs this law on vcan-sim's `load3-comanip` (default `T`, `T_0`,
//! `F_db = 4 N`, `D = 400 N·s/m`) and prints the figures below (`cargo test --test integration assist_load3::
//! -- --nocapture`):
//! - **Passive operator.** The leg drifts by ≈ 1 mm over 2 s in both phases for `Φ = 0` and
//!   `Φ = 1` (30 mm and 220 mm without the deadband and the damping), and by 0.5–1.0 mm for each
//!   of the noise seeds 1–12 (`Φ = 1`). `F_db` must clear the passive estimate's peaks: with
//!   `F_db = 3 N` two of the first seven seeds drift by 27–31 mm (noise lifts the frozen
//!   estimate's x component over the deadband once, and from then on it alternates in sign from
//!   one cycle to the next, ±13–23 N).
//! - **Pushing operator.** The assisted leg ends 36.8 mm from the set point, the human alone
//!   7.1 mm; saturation is left after 50 ms against 42 ms. The estimate amplified is `F_H` *less
//!   the joint friction* (Lichiardopol et al. leave friction to the estimate), so in the
//!   friction-limited final approach the assist adds no net force, and `D` slows that approach
//!   further. The assisted leg is not stalled: over the last 0.5 s of 6 it still creeps towards
//!   the set point at 4.1 mm/s (the human alone at 0.9 mm/s). Near `F_db` the gain `g` is ≈ 0,
//!   so the amplification phase adds almost nothing, while the estimation phase (half of each
//!   cycle) holds the leg against the human. The human alone ends where its force has fallen
//!   to 1.77 N (7.08 mm × 250 N/m); to beat it the assist would have to amplify forces below
//!   that level, where the passive estimate's noise (peaks of 2.3–4.4 N over seeds 1–6) is as
//!   large as the force.
//! - **Friction in the model** (`force.robust.model_friction` with the plant's joint friction,
//!   `T = 20 ms`, `T_0 = 5 ms`, `F_db = 2 N`, `D = 300`: the test's
//!   `config_friction_compensated`). The passive drift stays ≈ 2 mm with the test's seed (seed 4:
//!   6–17 mm) and saturation is left after 40 ms (42 ms alone); the final error is 4.2 mm, but it
//!   is not robust to `F_db` and `D` (8–40 mm for `F_db` in 0.5–2 N, `D` in 300–700 N·s/m).
//!
//! **What limits it: the estimate frozen for the amplification is not the operator's force
//! while the leg moves.** The test prints the frozen `F̂_E` against the operator's force at each
//! freeze: over the approach (0.5–1.5 s, `|F_H|` ≈ 97 N rms) it is off by 28 N rms with the
//! default cycle (`T_0 = 25 ms`) and by 188 N rms with `T_0 = 5 ms`. The error is a transient
//! of every switch from the amplification phase back to the estimation phase:
//! - the command steps from `τ_lin + Ψ Jᵀ F̂_E` to `τ_lin + Jᵀ F̂`, and the estimator assumes
//!   the step acts at once (Lichiardopol et al.: `τ` applied = `τ` commanded);
//! - it acts late: one sample of command delay, and the drive's torque loop (60 Hz in
//!   `load3-comanip`); `τ_lin`'s `M_R q̈` uses a differentiated acceleration that lags the
//!   step as well. The difference is booked as external force.
//!
//! A short `T_0` freezes that transient and amplifies it; a long one puts a long hold in the
//! human's amplified loop (item 3 above). In the final approach (3–6 s, `|F_H|` 1.5–2.5 N,
//! near the friction stall of the human alone) the estimate with friction in the model is
//! 1–5 N off, as large as the force: whatever deadband holds the passive leg also decides where
//! the assisted load stops, which is why the final error is not robust. The configuration
//! therefore refuses this law on a robot with gravity in its plane (unless
//! `force.assist.allow_on_gravity_robot`), and offers the admittance law of
//! [`super::admittance`] there, which holds the passive leg and follows the pushing operator
//! (the `admittance_*` tests of `tests/integration/assist_load3.rs`).
//!
//! # Safety logic
//! A command is *active* only when all hold: assist enabled in config, the last `AssistEnable`
//! frame had `Enable = 1` and arrived no more than `enable_timeout_s` ago, the caller's inputs
//! are valid (fresh sensors, valid estimator output) and the requested torques are finite.
//! Otherwise the command is zero torque with `active = false` and an [`Inhibit`] reason, *in the
//! same step* the condition is first seen (so at most one 1 ms cycle after the enable timeout
//! expires, within the required 2 cycles). Active commands are clipped per joint to
//! `±max_torque_nm` and rate limited to `max_rate_nm_per_s·dt` per step (the limiter starts
//! from zero torque on every activation); `limited` reports any clipping. Dropping to zero on
//! inhibition is *not* rate limited.
//!
//! # Use per 1 ms cycle
//! 1. `plan = state.plan(&p, now_ns, inputs_valid)` — decides activity and the phase;
//! 2. if `plan.restart`: reset the robust estimator (fresh state: null initial estimate, so
//!    the first commands do not carry an estimate integrated while the loop was open);
//! 3. run the estimator with `hold = plan.hold_estimate()`;
//! 4. `cmd = state.command(&p, &plan, &AssistTorques { … })` and emit `AssistCommand`.
//!
//! Allocation-free and panic-free.

use super::ForceParamError;
use hodo_model::{ChainModel, JointVector, MAX_JOINTS};

/// Immutable assist parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssistParams {
    enabled: bool,
    cycle_ns: u64,
    estimation_ns: u64,
    phi: f64,
    psi: f64,
    max_torque_nm: [f64; MAX_JOINTS],
    max_step_nm: [f64; MAX_JOINTS],
    max_rate_nm_per_s: [f64; MAX_JOINTS],
    enable_timeout_ns: u64,
    dt_s: f64,
    joints: usize,
    damping_n_s_per_m: f64,
    deadband_n: f64,
}

/// Phase of the assist cycle (the DBC `Phase` bit: 0 estimation, 1 amplification).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AssistPhase {
    /// `[kT, kT + T_0)`: estimate, apply `τ_lin + Jᵀ F̂`.
    #[default]
    Estimation,
    /// `[kT + T_0, (k+1)T)`: hold the estimate, apply `τ_lin + Ψ Jᵀ F̂_H`.
    Amplification,
}

impl AssistPhase {
    /// The DBC `Phase` bit.
    pub fn bit(self) -> bool {
        matches!(self, AssistPhase::Amplification)
    }
}

/// Why commanding is inhibited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Inhibit {
    /// Assist disabled in config.
    Disabled,
    /// No enable frame seen yet, or the last one had `Enable = 0`.
    NotEnabled,
    /// The enable frame stopped arriving (timeout).
    EnableTimeout,
    /// Stale or invalid sensor inputs or estimator output.
    InvalidInputs,
}

impl AssistParams {
    /// Validate and build. `cycle_s = T`, `estimation_s = T_0` (both rounded to ns), `phi = Φ`,
    /// `dt_s` the gateway period (for the rate limit), `joints` the joint count.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        enabled: bool,
        cycle_s: f64,
        estimation_s: f64,
        phi: f64,
        max_torque_nm: [f64; MAX_JOINTS],
        max_rate_nm_per_s: [f64; MAX_JOINTS],
        enable_timeout_s: f64,
        dt_s: f64,
        joints: usize,
    ) -> Result<Self, ForceParamError> {
        if !(cycle_s.is_finite() && cycle_s > 0.0 && cycle_s < 10.0) {
            return Err(ForceParamError::new(
                "force.assist.cycle_s",
                format!("must be in (0, 10) s, got {cycle_s}"),
            ));
        }
        if !(estimation_s.is_finite() && estimation_s > 0.0 && estimation_s <= cycle_s) {
            return Err(ForceParamError::new(
                "force.assist.estimation_s",
                format!(
                    "must be in (0, cycle_s = {cycle_s}] s (= cycle_s: the estimation phase only), got {estimation_s}"
                ),
            ));
        }
        if !(phi.is_finite() && phi >= 0.0) {
            return Err(ForceParamError::new(
                "force.assist.phi",
                format!("must be >= 0 and finite, got {phi}"),
            ));
        }
        let estimation_only = (estimation_s * 1e9).round() >= (cycle_s * 1e9).round();
        if estimation_only && phi != 0.0 {
            return Err(ForceParamError::new(
                "force.assist.phi",
                format!(
                    "must be 0 with estimation_s = cycle_s = {cycle_s} s (the estimation phase only: nothing is amplified), got {phi}; for amplification make estimation_s shorter than cycle_s"
                ),
            ));
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ForceParamError::new(
                "force.assist.dt_s",
                format!("must be positive and finite, got {dt_s}"),
            ));
        }
        if !(1..=MAX_JOINTS).contains(&joints) {
            return Err(ForceParamError::new(
                "force.assist.joints",
                format!("must be 1..={MAX_JOINTS}, got {joints}"),
            ));
        }
        if !(enable_timeout_s.is_finite() && enable_timeout_s > 0.0 && enable_timeout_s < 10.0) {
            return Err(ForceParamError::new(
                "force.assist.enable_timeout_s",
                format!("must be in (0, 10) s, got {enable_timeout_s}"),
            ));
        }
        let mut max_step = [0.0; MAX_JOINTS];
        for i in 0..MAX_JOINTS {
            if !(max_torque_nm[i].is_finite() && max_torque_nm[i] >= 0.0) {
                return Err(ForceParamError::new(
                    format!("force.assist.max_torque_nm[{i}]"),
                    format!("must be >= 0 and finite, got {}", max_torque_nm[i]),
                ));
            }
            if !(max_rate_nm_per_s[i].is_finite() && max_rate_nm_per_s[i] > 0.0) {
                return Err(ForceParamError::new(
                    format!("force.assist.max_rate_nm_per_s[{i}]"),
                    format!("must be positive and finite, got {}", max_rate_nm_per_s[i]),
                ));
            }
            max_step[i] = max_rate_nm_per_s[i] * dt_s;
        }
        let cycle_ns = (cycle_s * 1e9).round() as u64;
        let estimation_ns = (estimation_s * 1e9).round() as u64;
        // T_0 = T: no amplification phase, so no Ψ (0 rather than the division by zero).
        let psi = if estimation_only {
            0.0
        } else {
            (phi * cycle_s + estimation_s) / (cycle_s - estimation_s)
        };
        Ok(Self {
            enabled,
            cycle_ns,
            estimation_ns,
            phi,
            psi,
            max_torque_nm,
            max_step_nm: max_step,
            max_rate_nm_per_s,
            enable_timeout_ns: (enable_timeout_s * 1e9).round() as u64,
            dt_s,
            joints,
            damping_n_s_per_m: 0.0,
            deadband_n: 0.0,
        })
    }

    /// A copy with the amplification phase's damping `D` (N·s/m; see [`AssistState::command_with`]).
    /// Negative or non-finite values are an error.
    pub fn with_damping_n_s_per_m(mut self, d: f64) -> Result<Self, ForceParamError> {
        self.damping_n_s_per_m =
            ForceParamError::non_negative("force.assist.damping_n_s_per_m", d)?;
        Ok(self)
    }

    /// A copy with the deadband `F_db` (N) on the estimated human force.
    pub fn with_deadband_n(mut self, f: f64) -> Result<Self, ForceParamError> {
        self.deadband_n = ForceParamError::non_negative("force.assist.deadband_n", f)?;
        Ok(self)
    }

    /// The deadband `F_db` (N), 0 = none (Lichiardopol et al.).
    pub fn deadband_n(&self) -> f64 {
        self.deadband_n
    }

    /// The gain on the frozen estimate `Jᵀ F̂_E` in the amplification phase for an estimate of
    /// magnitude `force_n` (N): `(1 + Ψ) s − 1`, `s = max(0, 1 − F_db/|F̂_E|)` (`Ψ` when
    /// `F_db = 0`).
    pub fn estimate_gain(&self, force_n: f64) -> f64 {
        (1.0 + self.psi) * self.deadband_scale(force_n) - 1.0
    }

    /// `s(f) = max(0, 1 − F_db/f)` for an estimate of magnitude `force_n` (N); 1 without a
    /// deadband.
    pub fn deadband_scale(&self, force_n: f64) -> f64 {
        if self.deadband_n <= 0.0 {
            1.0
        } else if force_n > self.deadband_n {
            1.0 - self.deadband_n / force_n
        } else {
            0.0
        }
    }

    /// The amplification phase's damping `D` (N·s/m), 0 = none (Lichiardopol et al.).
    pub fn damping_n_s_per_m(&self) -> f64 {
        self.damping_n_s_per_m
    }

    /// The paper's comanipulation setting (Sec. 5.2): enabled, `T = 10 ms`, `T_0 = 5 ms`,
    /// `Φ = 3` (Ψ = 7), 2 joints at 10 kHz, limits far above the paper's loads (the paper has none: 1e4 N·m, 1e8 N·m/s), 10 ms enable
    /// timeout.
    pub fn paper_2link() -> Result<Self, ForceParamError> {
        Self::new(
            true,
            0.010,
            0.005,
            3.0,
            [1e4; MAX_JOINTS],
            [1e8; MAX_JOINTS],
            0.010,
            1e-4,
            2,
        )
    }

    /// Default for the rehabilitation robot at 1 kHz: **disabled**; `T = 50 ms`,
    /// `T_0 = 25 ms` (> `T_s` ≈ 21 ms of [`super::robust::RobustParams::rehab_default`]),
    /// `Φ = 1` (Ψ = 3), limits 40/30/15 N·m and 20 000 N·m/s, 10 ms enable timeout.
    pub fn rehab_default() -> Self {
        let joints = ChainModel::rehab_3link().joints();
        match Self::new(
            false,
            0.050,
            0.025,
            1.0,
            [40.0, 30.0, 15.0],
            [2e4; MAX_JOINTS],
            0.010,
            1e-3,
            joints,
        ) {
            Ok(p) => p,
            Err(_) => Self {
                enabled: false,
                cycle_ns: 50_000_000,
                estimation_ns: 25_000_000,
                phi: 1.0,
                psi: 3.0,
                max_torque_nm: [0.0; MAX_JOINTS],
                max_step_nm: [0.0; MAX_JOINTS],
                max_rate_nm_per_s: [1.0; MAX_JOINTS],
                enable_timeout_ns: 10_000_000,
                dt_s: 1e-3,
                joints,
                damping_n_s_per_m: 0.0,
                deadband_n: 0.0,
            },
        }
    }

    /// `Ψ = (Φ T + T_0)/(T − T_0)`.
    pub fn psi(&self) -> f64 {
        self.psi
    }
    /// `Φ`.
    pub fn phi(&self) -> f64 {
        self.phi
    }
    /// `T` (s).
    pub fn cycle_s(&self) -> f64 {
        self.cycle_ns as f64 * 1e-9
    }
    /// `T_0` (s).
    pub fn estimation_s(&self) -> f64 {
        self.estimation_ns as f64 * 1e-9
    }
    /// Enabled in config.
    pub fn enabled(&self) -> bool {
        self.enabled
    }
    /// `T_0 = T`: every step is in the estimation phase (no amplification, `Ψ = 0`).
    pub fn estimation_only(&self) -> bool {
        self.estimation_ns >= self.cycle_ns
    }
    /// Enable-frame timeout (s).
    pub fn enable_timeout_s(&self) -> f64 {
        self.enable_timeout_ns as f64 * 1e-9
    }
    /// A copy with `enabled` changed.
    pub fn with_enabled(mut self, on: bool) -> Self {
        self.enabled = on;
        self
    }
}

/// Torques requested of the assist logic for this step (N·m), from the robust estimator's
/// [`super::robust::RobustOutput`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AssistTorques {
    /// The estimator output is valid.
    pub valid: bool,
    /// `τ_lin`.
    pub tau_lin_nm: JointVector,
    /// `Jᵀ F̂` (estimation phase).
    pub control_nm: JointVector,
    /// `Jᵀ F̂_E`, frozen during amplification.
    pub estimate_nm: JointVector,
}

/// Decision of [`AssistState::plan`] for one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AssistPlan {
    /// Commands will be live this step (before the estimator-validity check of `command`).
    pub active: bool,
    /// Phase of the cycle.
    pub phase: AssistPhase,
    /// Assist just became active: reset the robust estimator before stepping it.
    pub restart: bool,
    /// Why inactive.
    pub inhibit: Option<Inhibit>,
}

impl AssistPlan {
    /// Whether the estimator must freeze its estimate this step.
    pub fn hold_estimate(&self) -> bool {
        self.active && self.phase == AssistPhase::Amplification
    }
}

/// One command (the DBC `AssistCommand` frame's content).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AssistCommand {
    /// Joint torques (N·m), zero when inactive.
    pub torque_nm: [f64; MAX_JOINTS],
    /// Command is live.
    pub active: bool,
    /// Phase of the cycle.
    pub phase: AssistPhase,
    /// A torque or rate limit clipped some joint.
    pub limited: bool,
    /// Why inactive (`None` when active).
    pub inhibit: Option<Inhibit>,
}

impl AssistCommand {
    /// `AssistInhibited` of `GatewayStatus`: enabled in config but not commanding.
    pub fn inhibited(&self) -> bool {
        !self.active && !matches!(self.inhibit, Some(Inhibit::Disabled))
    }
}

/// Per-run state. Reset = [`AssistState::new`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AssistState {
    last_enable: Option<u64>,
    enable_bit: bool,
    active: bool,
    origin: u64,
    prev_torque: [f64; MAX_JOINTS],
}

impl AssistState {
    /// Fresh state: inactive, no enable seen.
    pub fn new() -> Self {
        Self::default()
    }

    /// Handle a decoded `AssistEnable` frame received at `now_ns` (ns, any fixed epoch: the same
    /// time base as [`Self::plan`]).
    pub fn handle_enable(&mut self, now_ns: u64, enable: bool) {
        self.last_enable = Some(now_ns);
        self.enable_bit = enable;
    }

    /// Whether assist is currently live.
    pub fn is_active(&self) -> bool {
        self.active
    }

    fn inhibit_reason(&self, p: &AssistParams, now_ns: u64, inputs_valid: bool) -> Option<Inhibit> {
        if !p.enabled {
            return Some(Inhibit::Disabled);
        }
        match self.last_enable {
            None => return Some(Inhibit::NotEnabled),
            Some(t) => {
                if now_ns.saturating_sub(t) > p.enable_timeout_ns {
                    return Some(Inhibit::EnableTimeout);
                }
                if !self.enable_bit {
                    return Some(Inhibit::NotEnabled);
                }
            }
        }
        if !inputs_valid {
            return Some(Inhibit::InvalidInputs);
        }
        None
    }

    fn stop(&mut self) {
        self.active = false;
        self.prev_torque = [0.0; MAX_JOINTS];
    }

    /// Decide this step's activity and phase. `inputs_valid`: all sensor inputs fresh and valid.
    pub fn plan(&mut self, p: &AssistParams, now_ns: u64, inputs_valid: bool) -> AssistPlan {
        match self.inhibit_reason(p, now_ns, inputs_valid) {
            Some(r) => {
                self.stop();
                AssistPlan {
                    active: false,
                    phase: AssistPhase::Estimation,
                    restart: false,
                    inhibit: Some(r),
                }
            }
            None => {
                let restart = !self.active;
                if restart {
                    self.active = true;
                    self.origin = now_ns;
                    self.prev_torque = [0.0; MAX_JOINTS];
                }
                let in_cycle = now_ns.saturating_sub(self.origin) % p.cycle_ns.max(1);
                let phase = if in_cycle < p.estimation_ns {
                    AssistPhase::Estimation
                } else {
                    AssistPhase::Amplification
                };
                AssistPlan {
                    active: true,
                    phase,
                    restart,
                    inhibit: None,
                }
            }
        }
    }

    /// Form the command of this step from the plan and the estimator's torques.
    pub fn command(
        &mut self,
        p: &AssistParams,
        plan: &AssistPlan,
        t: &AssistTorques,
    ) -> AssistCommand {
        self.command_with(p, plan, t, p.psi, &JointVector::zeros())
    }

    /// [`Self::command`] with the amplification phase's torque `τ_lin + estimate_gain·Jᵀ F̂_E +
    /// amplification_extra_nm` (N·m): the pipeline passes [`AssistParams::estimate_gain`] and
    /// the damping `−D Jᵀ J q̇` (module docs, "Deadband and damping").
    pub fn command_with(
        &mut self,
        p: &AssistParams,
        plan: &AssistPlan,
        t: &AssistTorques,
        estimate_gain: f64,
        amplification_extra_nm: &JointVector,
    ) -> AssistCommand {
        if !plan.active || !self.active {
            self.stop();
            return AssistCommand {
                phase: plan.phase,
                inhibit: plan.inhibit.or(Some(Inhibit::InvalidInputs)),
                ..AssistCommand::default()
            };
        }
        let mut want = [0.0; MAX_JOINTS];
        for (i, w) in want.iter_mut().enumerate().take(p.joints) {
            *w = match plan.phase {
                AssistPhase::Estimation => t.tau_lin_nm[i] + t.control_nm[i],
                AssistPhase::Amplification => {
                    t.tau_lin_nm[i] + estimate_gain * t.estimate_nm[i] + amplification_extra_nm[i]
                }
            };
        }
        if !t.valid || !want.iter().all(|x| x.is_finite()) {
            self.stop();
            return AssistCommand {
                phase: plan.phase,
                inhibit: Some(Inhibit::InvalidInputs),
                ..AssistCommand::default()
            };
        }
        let mut out = [0.0; MAX_JOINTS];
        let mut limited = false;
        for i in 0..p.joints {
            let lim = p.max_torque_nm[i];
            let mut v = want[i].clamp(-lim, lim);
            let prev = self.prev_torque[i];
            let step = p.max_step_nm[i];
            v = v.clamp(prev - step, prev + step);
            if v != want[i] {
                limited = true;
            }
            out[i] = v;
        }
        self.prev_torque = out;
        AssistCommand {
            torque_nm: out,
            active: true,
            phase: plan.phase,
            limited,
            inhibit: None,
        }
    }
}

#[cfg(test)]
mod tests;
