//! The per-cycle force pipeline of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust
//! disturbance estimation for human–robotic comanipulation" (John Wiley & Sons, 2013): velocity
//! source, acceleration source, the assist plan, the robust estimator and the assist command, and
//! the NDOB baseline, as one step. Config/state split: the immutable [`ForceParams`] +
//! [`ForceState`] (reset = [`ForceState::new`]). Plain numbers in ([`ForceInput`]), plain numbers
//! out ([`ForceOutput`]); no heap allocation, no panic.

use super::{
    AccelSource, AdmittanceInput, AdmittanceParams, AdmittanceState, AidedVelocity, AssistCommand,
    AssistPhase, AssistState, AssistTorques, ForceParams, LoadWeight, NdobState, NumDiff,
    RobustInput, RobustState, VelocitySource,
};
use hodo_model::{well_conditioned, JointVector, LinkFrames, MAX_JOINTS};

/// Inputs of one cycle (SI units; entries `≥` the model's joint count are ignored).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceInput {
    /// Link angles (rad).
    pub q: JointVector,
    /// Joint velocities of the estimation core (rad/s): the encoder velocity.
    pub dq: JointVector,
    /// HODO joint accelerations of the estimation core (rad/s²).
    pub hodo_ddq: JointVector,
    /// Accelerometer-derived joint accelerations before the low-pass (rad/s²), `None` where the
    /// accelerometer estimate of that joint is invalid this cycle.
    pub accel_rad_s2: [Option<f64>; MAX_JOINTS],
    /// Joint torques measured by the series-elastic joints (N·m, Hooke's law on the two
    /// encoders): the torque acting on the links, the NDOB's `τ`.
    pub torque_nm: JointVector,
    /// Time of the cycle (ns, the time base of [`ForceState::handle_enable`]).
    pub now_ns: u64,
    /// Every sensor input of this cycle is present and valid and the estimation core's outputs
    /// the pipeline depends on are valid and finite.
    pub inputs_ok: bool,
}

/// Outputs of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceOutput {
    /// Cartesian interaction force `F̂_E` (N), base frame.
    pub force_n: [f64; 2],
    /// `force_n` is a force: the estimator ran on valid inputs, `J` is not singular, the values
    /// are finite and the assist loop is closed (with the loop open the estimator's state is not
    /// a force, Lichiardopol et al., Sec. 3.2).
    pub force_valid: bool,
    /// The assist command of this cycle, when `force.assist.enabled` (zero torque with
    /// `active = false` while inhibited).
    pub assist: Option<AssistCommand>,
    /// The NDOB baseline's Cartesian force `J^{-T} τ̂_d` (N), base frame; it holds the
    /// interaction force and the load-mass error `(m − m_nom)` times the load's acceleration
    /// and gravity ([`super::ndob`]).
    pub ndob_force_n: [f64; 2],
    /// `ndob_force_n` is valid: the NDOB is enabled (`force.ndob.enabled`), its inputs of this
    /// cycle are valid, `J` is not singular and the values are finite. Unlike the robust force
    /// it needs no closed loop: it observes the measured joint torque.
    pub ndob_force_valid: bool,
}

/// Per-run state of the pipeline. Reset = [`ForceState::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceState {
    robust: RobustState,
    assist: AssistState,
    numdiff: NumDiff,
    aided: [AidedVelocity; MAX_JOINTS],
    weight: LoadWeight,
    ndob: Option<NdobState>,
    admittance: AdmittanceState,
}

impl ForceState {
    /// Fresh state for `p`: estimator chain at zero, assist inactive with no enable seen,
    /// velocity observers and the differentiator unprimed.
    pub fn new(p: &ForceParams) -> Self {
        Self {
            robust: RobustState::new(&p.robust),
            assist: AssistState::new(),
            numdiff: NumDiff::new(),
            aided: [AidedVelocity::new(); MAX_JOINTS],
            weight: LoadWeight::new(),
            ndob: p.ndob.as_ref().map(NdobState::new),
            admittance: AdmittanceState::new(),
        }
    }

    /// Handle a decoded `AssistEnable` frame received at `now_ns` (see
    /// [`AssistState::handle_enable`]).
    pub fn handle_enable(&mut self, now_ns: u64, enable: bool) {
        self.assist.handle_enable(now_ns, enable);
    }

    /// Whether the assist is currently live.
    pub fn assist_active(&self) -> bool {
        self.assist.is_active()
    }

    /// One cycle (1 kHz), in this order:
    /// 1. Velocity: `encoder` takes `input.dq`; `accelerometer_aided` fuses, per joint, the link
    ///    angle with the accelerometer acceleration while `inputs_ok`
    ///    (`dq[j] = aided[j].step(q[j], accel[j], dq[j])`), and resets that joint's observer
    ///    otherwise (the encoder velocity is used then).
    /// 2. Acceleration: the differentiator steps on the velocities every cycle;
    ///    `ddq = numdiff.step(dq)` for `acceleration = numdiff`, `ddq = hodo_ddq` for `hodo`.
    /// 3. `plan = assist.plan(now, inputs_ok)`.
    /// 4. The robust state and the load weight ([`super::weight`]) are reset when the assist
    ///    just became active (`plan.restart`) or is inactive: with the loop open its state is
    ///    not a force (Lichiardopol et al., Sec. 3.2).
    /// 5. On a robot with gravity in its plane, while the weight calibrates the phase is the
    ///    estimation phase (`plan.phase = Estimation`, no amplification).
    /// 6. `est = robust.step(RobustInput { q, dq, ddq }, plan.hold_estimate())`; while
    ///    calibrating, `weight.observe(est.force_n)`.
    /// 7. `cmd = assist.command(plan, AssistTorques { valid: est.valid && inputs_ok, tau_lin:
    ///    est.tau_lin_nm + τ_w, control: est.control_torque_nm, estimate:
    ///    est.estimate_torque_nm })` with the gravity term `τ_w = −m̂ Jᵀ g_vec` once calibrated
    ///    (zero before and without gravity); always formed, so the assist state follows;
    ///    returned only when the assist is enabled. In the amplification phase the gain on
    ///    the estimate is `AssistParams::estimate_gain(|est.force_n|)` and the damping
    ///    `−D Jᵀ J dq` is added (both `Ψ` and zero by default; [`super::assist`]).
    /// 8. `force_n = F̂_E + m̂ g_vec` (the external force including the load's weight, as
    ///    without the assist); `force_valid = est.valid && est.force_valid && inputs_ok &&
    ///    plan.active`, `force_n` finite and `σ_min(J(q)) ≥ force.min_singular_value_m` (the
    ///    flag only: the loop and the assist command run on as before).
    /// 9. NDOB (when `force.ndob.enabled`): while `inputs_ok`, `ndob.step(q, dq,
    ///    input.torque_nm)` with the velocity of step 1 (the robust estimator's source, so the
    ///    two are compared on the same velocity: the NDOB's `p = c M̂ q̇` passes the velocity's
    ///    noise times `c` straight through) and the measured joint torque; otherwise the NDOB
    ///    is reset (its state would integrate a torque it did not see), and its next step
    ///    starts again from `τ̂_d = 0`.
    ///
    /// With `force.robust.enabled = false` (and so no assist) steps 2–8 are skipped: only the
    /// velocity source and the NDOB run, and `force_valid` is false.
    pub fn step(&mut self, p: &ForceParams, input: &ForceInput) -> ForceOutput {
        self.step_with_frames(p, input, None)
    }

    /// [`Self::step`] with the link frames of this cycle's `input.q` when the caller has them
    /// (the estimator of the same cycle computed them, [`hodo_estimation::estimator::EstimatorState::frames`]):
    /// the NDOB and the robust estimator then evaluate their models without trigonometry. Frames
    /// of another configuration or of other link lengths are not used; the outputs are the same
    /// bit for bit either way.
    pub fn step_with_frames(
        &mut self,
        p: &ForceParams,
        input: &ForceInput,
        frames: Option<&LinkFrames>,
    ) -> ForceOutput {
        let q = input.q;
        let mut dq = input.dq;
        if p.velocity == VelocitySource::AccelerometerAided {
            for j in 0..p.robust.model().joints().min(MAX_JOINTS) {
                if input.inputs_ok {
                    dq[j] =
                        self.aided[j].step(&p.aided_velocity, q[j], input.accel_rad_s2[j], dq[j]);
                } else {
                    self.aided[j] = AidedVelocity::new();
                }
            }
        }
        let (ndob_force_n, ndob_force_valid) = self.step_ndob(p, input, &dq, frames);
        let mut out = if let Some(ap) = &p.admittance {
            self.step_admittance(p, ap, input, dq)
        } else if p.robust_enabled {
            self.step_robust(p, input, dq, frames)
        } else {
            ForceOutput::default()
        };
        out.ndob_force_n = ndob_force_n;
        out.ndob_force_valid = ndob_force_valid;
        out
    }

    fn step_ndob(
        &mut self,
        p: &ForceParams,
        input: &ForceInput,
        dq: &JointVector,
        frames: Option<&LinkFrames>,
    ) -> ([f64; 2], bool) {
        let (Some(np), Some(state)) = (&p.ndob, self.ndob.as_mut()) else {
            return ([0.0; 2], false);
        };
        if !input.inputs_ok {
            *state = NdobState::new(np);
            return ([0.0; 2], false);
        }
        let o = state.step_with_frames(np, &input.q, dq, &input.torque_nm, frames);
        let valid = o.valid && o.force_valid && o.force_n.iter().all(|x| x.is_finite());
        (o.force_n, valid)
    }

    /// The admittance law ([`super::admittance`]) in place of steps 2–8: the assist plan (its
    /// phase replaced: estimation while the weight calibrates, amplification after), the
    /// weight calibration on the admittance observer's force, and the command through the
    /// assist's limits. `force_n` is the observer's external force including the load's
    /// weight, as the robust estimator's.
    fn step_admittance(
        &mut self,
        p: &ForceParams,
        ap: &AdmittanceParams,
        input: &ForceInput,
        dq: JointVector,
    ) -> ForceOutput {
        let mut plan = self.assist.plan(&p.assist, input.now_ns, input.inputs_ok);
        if plan.restart || !plan.active {
            self.admittance = AdmittanceState::new();
            self.weight = LoadWeight::new();
        }
        let calibrating = match &p.weight {
            Some(w) => self.weight.calibrating(w),
            None => false,
        };
        let load_kg = match &p.weight {
            Some(_) if calibrating => None,
            Some(_) => self.weight.mass_kg(),
            None => Some(0.0),
        };
        let out = if plan.active {
            self.admittance.step(
                ap,
                &AdmittanceInput {
                    q: input.q,
                    dq,
                    torque_nm: input.torque_nm,
                    load_kg,
                },
            )
        } else {
            super::AdmittanceOutput::default()
        };
        let mut force_n = out.force_n;
        if let Some(w) = &p.weight {
            if calibrating {
                self.weight.observe(
                    w,
                    out.force_n,
                    out.valid && out.force_valid && input.inputs_ok,
                );
            } else {
                force_n = self.weight.with_weight_n(w, force_n);
            }
        }
        plan.phase = if calibrating {
            AssistPhase::Estimation
        } else {
            AssistPhase::Amplification
        };
        let cmd = self.assist.command_with(
            &p.assist,
            &plan,
            &AssistTorques {
                valid: out.valid && input.inputs_ok,
                tau_lin_nm: out.torque_nm,
                ..AssistTorques::default()
            },
            0.0,
            &JointVector::zeros(),
        );
        let force_valid = out.valid
            && out.force_valid
            && input.inputs_ok
            && plan.active
            && force_n.iter().all(|x| x.is_finite());
        ForceOutput {
            force_n,
            force_valid,
            assist: p.assist.enabled().then_some(cmd),
            ..ForceOutput::default()
        }
    }

    fn step_robust(
        &mut self,
        p: &ForceParams,
        input: &ForceInput,
        dq: JointVector,
        frames: Option<&LinkFrames>,
    ) -> ForceOutput {
        let q = input.q;
        let nd = self.numdiff.step(&p.numdiff, &dq);
        let ddq = match p.acceleration {
            AccelSource::Numdiff => nd,
            AccelSource::Hodo => input.hodo_ddq,
        };
        let mut plan = self.assist.plan(&p.assist, input.now_ns, input.inputs_ok);
        if plan.restart || !plan.active {
            self.robust = RobustState::new(&p.robust);
            self.weight = LoadWeight::new();
        }
        let calibrating = match &p.weight {
            Some(w) if plan.active => self.weight.calibrating(w),
            _ => false,
        };
        if calibrating {
            plan.phase = AssistPhase::Estimation;
        }
        let est = self.robust.step_with_frames(
            &p.robust,
            &RobustInput { q, dq, ddq },
            plan.hold_estimate(),
            frames,
        );
        let mut tau_lin_nm = est.tau_lin_nm;
        let mut force_n = est.force_n;
        if let Some(w) = &p.weight {
            if calibrating {
                self.weight.observe(
                    w,
                    est.force_n,
                    est.valid && est.force_valid && input.inputs_ok,
                );
            } else if plan.active {
                tau_lin_nm += self.weight.torque_nm(w, p.robust.model(), &q);
                force_n = self.weight.with_weight_n(w, force_n);
            }
        }
        let f_abs = est.force_n[0].hypot(est.force_n[1]);
        let d = p.assist.damping_n_s_per_m();
        let jac = &est.jacobian;
        let damping_nm = if d > 0.0 && plan.hold_estimate() {
            -(jac.transpose() * (jac * dq)) * d
        } else {
            JointVector::zeros()
        };
        let cmd = self.assist.command_with(
            &p.assist,
            &plan,
            &AssistTorques {
                valid: est.valid && input.inputs_ok,
                tau_lin_nm,
                control_nm: est.control_torque_nm,
                estimate_nm: est.estimate_torque_nm,
            },
            p.assist.estimate_gain(f_abs),
            &damping_nm,
        );
        let force_valid = est.valid
            && est.force_valid
            && input.inputs_ok
            && plan.active
            && force_n.iter().all(|x| x.is_finite())
            && well_conditioned(jac, p.min_singular_value_m);
        ForceOutput {
            force_n,
            force_valid,
            assist: p.assist.enabled().then_some(cmd),
            ..ForceOutput::default()
        }
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    fn input(k: u64, inputs_ok: bool) -> ForceInput {
        let t = k as f64 * 1e-3;
        ForceInput {
            q: JointVector::new(-0.4 + 0.1 * t.sin(), 0.8, -0.3),
            dq: JointVector::new(0.1 * t.cos(), 0.0, 0.0),
            hodo_ddq: JointVector::new(-0.1 * t.sin(), 0.0, 0.0),
            accel_rad_s2: [Some(-0.1 * t.sin()), Some(0.0), None],
            torque_nm: JointVector::new(20.0, -5.0, 1.0),
            now_ns: k * 1_000_000,
            inputs_ok,
        }
    }

    #[test]
    fn open_loop_force_is_invalid_and_no_command_when_assist_disabled() {
        let p = ForceParams::rehab_default().expect("valid");
        let mut s = ForceState::new(&p);
        for k in 0..50 {
            let out = s.step(&p, &input(k, true));
            assert!(!out.force_valid, "assist disabled: the loop is open");
            assert!(out.assist.is_none());
        }
        assert!(!s.assist_active());
    }

    #[test]
    fn assist_closes_the_loop_while_enabled() {
        let mut cfg = super::super::ForceConfig::default();
        cfg.assist.enabled = true;
        cfg.robust.velocity = VelocitySource::AccelerometerAided;
        let p = ForceParams::from_config(&cfg, &hodo_model::ChainModel::rehab_3link(), 1e-3)
            .expect("valid");
        let mut s = ForceState::new(&p);
        let out = s.step(&p, &input(0, true));
        assert!(
            out.assist.is_some_and(|c| !c.active && c.inhibited()),
            "no enable seen yet"
        );
        for k in 1..20 {
            s.handle_enable(k * 1_000_000, true);
            let out = s.step(&p, &input(k, true));
            let c = out.assist.expect("assist enabled");
            assert!(c.active && s.assist_active(), "step {k}");
            assert!(out.force_valid, "step {k}");
            assert!(out.force_n.iter().all(|x| x.is_finite()));
        }
        let out = s.step(&p, &input(20, false));
        assert!(
            !out.force_valid
                && out
                    .assist
                    .is_some_and(|c| !c.active && c.torque_nm == [0.0; MAX_JOINTS])
        );
        assert_eq!(ForceState::new(&p), ForceState::new(&p));
    }

    /// On a robot with gravity in its plane the reported force is the estimate plus the held
    /// weight, `F̂_E + m̂ g_vec`, in both components. With the plane tilted (`g_vec = (3, −9.3)`
    /// m/s²) and a constant acceleration input the p = 1 chain integrates, so the estimate is
    /// linear in time (checked); the calibration takes `m̂ = mean (F̂_E·g_vec)/|g_vec|²` over
    /// the second half of its 0.2 s, and afterwards (estimation phase) the force is the
    /// extrapolated estimate plus `m̂ g_vec` (cargo-mutants: the x component's `+` as `−` passed, the other robots' gravity
    /// having no x component).
    #[test]
    fn reported_force_adds_the_held_weight_in_both_components() {
        let g = [3.0, -9.3];
        let model =
            hodo_model::ChainModel::new(hodo_model::ChainModel::rehab_3link().links(), g, 0.0)
                .expect("valid");
        let mut cfg = super::super::ForceConfig::default();
        cfg.assist.enabled = true;
        let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
        assert!(p.weight.is_some(), "gravity in the plane: calibration on");
        assert_eq!(p.acceleration, AccelSource::Hodo);
        let mut s = ForceState::new(&p);
        let inp = |k: u64| ForceInput {
            q: JointVector::new(-0.4, 0.8, -0.3),
            hodo_ddq: JointVector::new(0.5, -0.2, 0.1),
            now_ns: k * 1_000_000,
            inputs_ok: true,
            accel_rad_s2: [Some(0.0); MAX_JOINTS],
            ..ForceInput::default()
        };
        let mut f = vec![];
        for k in 0..300 {
            s.handle_enable(k * 1_000_000, true);
            f.push(s.step(&p, &inp(k)).force_n);
        }
        // During the calibration (steps 0..200) the reported force is the estimate itself.
        let slope = [f[150][0] - f[149][0], f[150][1] - f[149][1]];
        for k in [101, 180, 199] {
            for i in 0..2 {
                let d = f[k][i] - f[k - 1][i];
                assert!(
                    (d - slope[i]).abs() < 1e-9 * slope[i].abs().max(1.0),
                    "step {k}: not linear"
                );
            }
        }
        let g2 = g[0] * g[0] + g[1] * g[1];
        let m = f[100..200]
            .iter()
            .map(|e| (e[0] * g[0] + e[1] * g[1]) / g2)
            .sum::<f64>()
            / 100.0;
        assert!(m.abs() > 0.1, "m̂ {m}");
        // Step 210: the estimation phase of the first assist cycle after the calibration (the
        // amplification phase would freeze the estimate).
        let k = 210;
        let est = [
            f[199][0] + slope[0] * (k - 199) as f64,
            f[199][1] + slope[1] * (k - 199) as f64,
        ];
        let want = [est[0] + m * g[0], est[1] + m * g[1]];
        assert!(
            (f[k][0] - want[0]).abs() < 1e-6 && (f[k][1] - want[1]).abs() < 1e-6,
            "{:?} vs {want:?} (m̂ {m} kg)",
            f[k]
        );
    }

    /// Every activation starts afresh: after the enable lapses and returns, the load's weight
    /// is calibrated again (the first `T_w` = 0.2 s is one long estimation phase), although the
    /// assist cycle (`T_0` = 25 ms of 50) would otherwise amplify within it (cargo-mutants:
    /// the reset's `restart || !active` as `&&`, which never resets, passed).
    #[test]
    fn a_new_activation_calibrates_the_weight_again() {
        let mut cfg = super::super::ForceConfig::default();
        cfg.assist.enabled = true;
        let p = ForceParams::from_config(&cfg, &hodo_model::ChainModel::rehab_3link(), 1e-3)
            .expect("valid");
        assert!(
            p.weight.is_some(),
            "the rehabilitation robot has gravity in its plane"
        );
        let mut s = ForceState::new(&p);
        let phases = |s: &mut ForceState, ks: std::ops::Range<u64>, enable: bool| {
            ks.map(|k| {
                if enable {
                    s.handle_enable(k * 1_000_000, true);
                }
                s.step(&p, &input(k, true))
                    .assist
                    .map(|c| (c.active, c.phase))
            })
            .collect::<Vec<_>>()
        };
        let first = phases(&mut s, 0..300, true);
        let amplifying = |v: &[Option<(bool, AssistPhase)>]| {
            v.iter()
                .filter(|c| **c == Some((true, AssistPhase::Amplification)))
                .count()
        };
        assert_eq!(amplifying(&first[..200]), 0, "calibrating");
        assert!(
            amplifying(&first[200..]) > 0,
            "amplifying after the calibration"
        );
        // The enable lapses (10 ms timeout), then returns.
        let lapse = phases(&mut s, 300..330, false);
        assert!(
            lapse[20..].iter().all(|c| c.is_some_and(|(a, _)| !a)),
            "inactive"
        );
        let again = phases(&mut s, 330..700, true);
        assert!(
            again.iter().all(|c| c.is_some_and(|(a, _)| a)),
            "active again"
        );
        assert_eq!(amplifying(&again[..200]), 0, "calibrating again");
        assert!(amplifying(&again[200..]) > 0);
    }

    #[test]
    fn ndob_runs_on_the_measured_torque_without_the_robust_estimator_and_resets_on_bad_inputs() {
        let mut cfg = super::super::ForceConfig::default();
        cfg.robust.enabled = false;
        assert!(cfg.ndob.enabled, "on by default");
        let model = hodo_model::ChainModel::rehab_3link();
        let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
        let np = p.ndob.expect("ndob params");
        let mut s = ForceState::new(&p);
        let mut direct = NdobState::new(&np);
        for k in 0..30 {
            let i = input(k, true);
            let out = s.step(&p, &i);
            let d = direct.step(&np, &i.q, &i.dq, &i.torque_nm);
            assert!(out.ndob_force_valid && d.force_valid, "step {k}");
            assert_eq!(
                out.ndob_force_n, d.force_n,
                "step {k}: the encoder velocity, as given"
            );
            assert!(!out.force_valid && out.assist.is_none());
        }
        assert_ne!(s.step(&p, &input(30, true)).ndob_force_n, [0.0; 2]);
        let out = s.step(&p, &input(31, false));
        assert!(!out.ndob_force_valid);
        // After the bad cycle the NDOB starts again from a null estimate (as a fresh one).
        let mut fresh = NdobState::new(&np);
        let i = input(32, true);
        let out = s.step(&p, &i);
        assert_eq!(
            out.ndob_force_n,
            fresh.step(&np, &i.q, &i.dq, &i.torque_nm).force_n
        );
        cfg.ndob.enabled = false;
        let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
        let mut s = ForceState::new(&p);
        assert!(!s.step(&p, &input(0, true)).ndob_force_valid);
    }

    /// With the torque form at the stretched pose (`J` singular) the estimate is no valid
    /// Cartesian force, so the load-weight calibration takes no sample from it: after its
    /// 0.2 s there is no mass (and the assist keeps calibrating) rather than a mass of 0 kg
    /// from the zero force the step reports (cargo-mutants: the sample's validity
    /// `valid && force_valid && inputs_ok` as `(valid && force_valid) || inputs_ok` passed).
    #[test]
    fn a_singular_pose_gives_the_weight_calibration_no_sample() {
        let mut cfg = super::super::ForceConfig::default();
        cfg.assist.enabled = true;
        cfg.robust.form = super::super::EtaForm::Torque;
        let p = ForceParams::from_config(&cfg, &hodo_model::ChainModel::rehab_3link(), 1e-3)
            .expect("valid");
        let w = p
            .weight
            .as_ref()
            .expect("gravity in the plane: calibration on");
        let mut s = ForceState::new(&p);
        for k in 0..300 {
            s.handle_enable(k * 1_000_000, true);
            let mut i = input(k, true);
            if k >= 50 {
                i.q = JointVector::new(0.3, 0.0, 0.0);
            }
            let out = s.step(&p, &i);
            assert!(k < 50 || !out.force_valid, "step {k}: {out:?}");
        }
        assert_eq!(s.weight.mass_kg(), None);
        assert!(s.weight.calibrating(w));
    }

    /// At the stretched pose (`J` singular) the NDOB still runs on valid inputs, but its
    /// Cartesian force is not reported valid (cargo-mutants: with `valid && force_valid` →
    /// `||` the step's own validity sufficed).
    #[test]
    fn ndob_force_is_invalid_at_a_singular_pose() {
        let mut cfg = super::super::ForceConfig::default();
        cfg.robust.enabled = false;
        let model = hodo_model::ChainModel::rehab_3link();
        let p = ForceParams::from_config(&cfg, &model, 1e-3).expect("valid");
        let mut s = ForceState::new(&p);
        let mut i = input(0, true);
        let out = s.step(&p, &i);
        assert!(out.ndob_force_valid, "a regular pose first");
        i.q = JointVector::new(0.3, 0.0, 0.0);
        i.now_ns += 1_000_000;
        let out = s.step(&p, &i);
        assert!(!out.ndob_force_valid, "{out:?}");
    }

    /// The admittance law's parameters on `model` (measured torque, so that a test can hold the
    /// leg with a given torque), assist enabled.
    fn admittance_params(model: &hodo_model::ChainModel) -> ForceParams {
        let mut cfg = super::super::ForceConfig::default();
        cfg.assist.enabled = true;
        cfg.assist.law = super::super::AssistLaw::Admittance;
        cfg.assist.admittance.torque_source = super::super::admittance::TorqueSource::Measured;
        ForceParams::from_config(&cfg, model, 1e-3).expect("valid")
    }

    /// A leg of `kg` held still at `q` by the measured torque (its gravity torque).
    fn held(model: &hodo_model::ChainModel, q: JointVector, kg: f64, k: u64) -> ForceInput {
        ForceInput {
            q,
            torque_nm: model.with_payload_kg(kg).gravity_torque(&q),
            now_ns: k * 1_000_000,
            inputs_ok: true,
            accel_rad_s2: [Some(0.0); MAX_JOINTS],
            ..ForceInput::default()
        }
    }

    /// With the admittance law the reported force is the external force including the load's
    /// weight, as the robust estimator's: while calibrating the observer's (nominal load
    /// included), after it the human's estimate plus `m̂ g_vec`. On a plane tilted so that
    /// gravity is (3, −9.3) m/s², with a 6 kg leg held still, both are ≈ 6 g_vec in both
    /// components, valid; the phase is Estimation while calibrating and Amplification after,
    /// and the calibrated mass is 6 kg (measured 6.004; cargo-mutants: the weight's `+` as `−` or `*` passed,
    /// the built-in robot's gravity having no x component, and so did dropping `force_n`).
    #[test]
    fn admittance_reports_the_external_force_with_the_held_weight() {
        let g = [3.0, -9.3];
        let model =
            hodo_model::ChainModel::new(hodo_model::ChainModel::rehab_3link().links(), g, 0.0)
                .expect("valid");
        let p = admittance_params(&model);
        let cal = p.weight.as_ref().expect("calibration").calibration_steps();
        let q = JointVector::new(1.2, -1.6, -0.4);
        let mut s = ForceState::new(&p);
        for k in 0..cal + 300 {
            s.handle_enable(k * 1_000_000, true);
            let out = s.step(&p, &held(&model, q, 6.0, k));
            let c = out.assist.expect("assist on");
            assert!(c.active, "step {k}");
            let calibrating = k < cal;
            assert_eq!(c.phase.bit(), !calibrating, "step {k}");
            if k > 200 {
                assert!(out.force_valid, "step {k}");
                assert!(
                    (out.force_n[0] - 18.0).abs() < 0.05 && (out.force_n[1] + 55.8).abs() < 0.05,
                    "step {k}: {:?}",
                    out.force_n
                );
            }
        }
        let m = s.weight.mass_kg().expect("calibrated");
        // Within 0.01 kg: the observer still converges from the nominal 9 kg over the window's
        // second half (e^(−c·0.1 s) = 0.7 % of the 3 kg at its start).
        assert!((m - 6.0).abs() < 0.01, "{m}");
    }

    /// The admittance law's force is invalid at a singular pose (the observer's `J^{-T}`), where
    /// the calibration takes no sample either (no mass after the window, so it goes on
    /// calibrating: Phase estimation), and with the assist not enabled (no command yet: the
    /// force is not reported valid before the loop runs).
    #[test]
    fn admittance_force_validity_and_the_calibrations_samples() {
        let model = hodo_model::ChainModel::rehab_3link();
        let p = admittance_params(&model);
        let cal = p.weight.as_ref().expect("calibration").calibration_steps();
        let mut s = ForceState::new(&p);
        let out = s.step(&p, &held(&model, JointVector::new(1.2, -1.6, -0.4), 8.0, 0));
        assert!(
            !out.force_valid && out.assist.is_some_and(|c| !c.active),
            "{out:?}"
        );
        let stretched = JointVector::new(0.3, 0.0, 0.0);
        for k in 1..cal + 50 {
            s.handle_enable(k * 1_000_000, true);
            let out = s.step(&p, &held(&model, stretched, 8.0, k));
            assert!(!out.force_valid, "step {k}: {out:?}");
            assert!(
                out.assist.is_some_and(|c| c.active && !c.phase.bit()),
                "step {k}"
            );
        }
        assert_eq!(s.weight.mass_kg(), None);
    }

    /// A new activation calibrates again: enabled through the calibration, then the enable
    /// stops (timeout: inhibited), then it comes back: the phase is Estimation again for a new
    /// calibration window (cargo-mutants: resetting only when `restart && !active` passed).
    /// And a non-finite input with `inputs_ok` set gives an inhibited command, not an active
    /// zero torque.
    #[test]
    fn admittance_recalibrates_on_reactivation_and_refuses_non_finite_inputs() {
        let model = hodo_model::ChainModel::rehab_3link();
        let p = admittance_params(&model);
        let cal = p.weight.as_ref().expect("calibration").calibration_steps();
        let q = JointVector::new(1.2, -1.6, -0.4);
        let mut s = ForceState::new(&p);
        let mut k = 0;
        while k < cal + 20 {
            s.handle_enable(k * 1_000_000, true);
            let _ = s.step(&p, &held(&model, q, 8.0, k));
            k += 1;
        }
        assert!(s.weight.mass_kg().is_some());
        for _ in 0..30 {
            let out = s.step(&p, &held(&model, q, 8.0, k));
            k += 1;
            let _ = out;
        }
        assert!(!s.assist_active(), "the enable timed out");
        s.handle_enable(k * 1_000_000, true);
        let out = s.step(&p, &held(&model, q, 8.0, k));
        k += 1;
        assert!(
            out.assist.is_some_and(|c| c.active && !c.phase.bit()),
            "{out:?}"
        );
        assert_eq!(s.weight.mass_kg(), None, "a new calibration");
        let mut bad = held(&model, q, 8.0, k);
        bad.q[0] = f64::NAN;
        s.handle_enable(k * 1_000_000, true);
        let out = s.step(&p, &bad);
        assert!(
            out.assist.is_some_and(
                |c| !c.active && c.inhibit == Some(super::super::Inhibit::InvalidInputs)
            ),
            "{out:?}"
        );
    }
}
