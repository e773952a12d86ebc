//! The per-cycle force pipeline of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust
//! disturbance estimation for human–robotic comanipulation" (John Wiley & Sons, 2013): velocity
//! source, acceleration source, the assist plan, the robust estimator and the assist command, and
//! the NDOB baseline, as one step. Config/state split: the immutable [`ForceParams`] +
//! [`ForceState`] (reset = [`ForceState::new`]). The estimation core's output in, read where it is
//! ([`ForceInput`] borrows it), plain numbers out ([`ForceOutput`]); no heap allocation, no
//! panic.

use super::{
    AccelSource, AdmittanceInput, AdmittanceParams, AdmittanceState, AidedVelocity, AssistCommand,
    AssistPhase, AssistState, AssistTorques, ForceParams, LoadWeight, NdobState, NumDiff,
    RobustInput, RobustState, VelocitySource,
};
use hodo_estimation::estimator::{CycleOutput, JointEstimate};
use hodo_model::{well_conditioned, JointVector, LinkFrames, MAX_JOINTS};

/// Inputs of one cycle: the estimation core's output read where it is (SI units; joints `≥`
/// the model's joint count are ignored).
#[derive(Debug, Clone, Copy)]
pub struct ForceInput<'a> {
    /// The estimation core's estimates of this cycle. Per joint the step reads the link angle
    /// `q_rad` (rad), the velocity `dq_rad_s` (rad/s: the encoder velocity), the HODO
    /// acceleration `hodo` (rad/s²), the accelerometer-derived acceleration before the
    /// low-pass `accelerometer_raw` (rad/s²; only where `valid.accelerometer`), and the joint
    /// torque `torque_nm` measured by the series-elastic joints (N·m, Hooke's law on the two
    /// encoders): the torque acting on the links, the NDOB's `τ`.
    pub estimates: &'a CycleOutput,
    /// Time of the cycle (ns, the time base of [`ForceState::handle_enable`]).
    pub now_ns: u64,
    /// Every sensor input of this cycle is present and valid and the estimation core's outputs
    /// the pipeline depends on are valid and finite.
    pub inputs_ok: bool,
}

/// The model's joint count: the joints of the estimates the step reads.
#[inline]
fn joints(p: &ForceParams) -> usize {
    p.robust.model().joints().min(MAX_JOINTS)
}

impl ForceInput<'_> {
    /// One estimate of each of the first `n` joints as a vector (zero beyond).
    #[inline]
    fn vector(&self, n: usize, f: impl Fn(&JointEstimate) -> f64) -> JointVector {
        let mut v = JointVector::zeros();
        for (j, e) in self.estimates.joints.iter().enumerate().take(n) {
            v[j] = f(e);
        }
        v
    }

    /// The accelerometer-derived acceleration of joint `j` before the low-pass (rad/s²),
    /// `None` where that estimate is invalid this cycle.
    #[inline]
    fn accel_rad_s2(&self, j: usize) -> Option<f64> {
        let e = &self.estimates.joints[j];
        e.valid.accelerometer.then_some(e.accelerometer_raw)
    }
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

    /// One cycle (1 kHz), on the estimates of `input` (`q`, `dq`, `hodo_ddq`, `accel` and
    /// `torque_nm` below: per joint their `q_rad`, `dq_rad_s`, `hodo`, `accelerometer_raw` and
    /// `torque_nm`), in this order:
    /// 1. Velocity: `encoder` takes `dq`; `accelerometer_aided` fuses, per joint, the link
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
    ///    torque_nm)` with the velocity of step 1 (the robust estimator's source, so the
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

    /// [`Self::step`] with the link frames of this cycle's joint angles when the caller has them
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
        let n = joints(p);
        let q = input.vector(n, |e| e.q_rad);
        let mut dq = input.vector(n, |e| e.dq_rad_s);
        if p.velocity == VelocitySource::AccelerometerAided {
            for j in 0..n {
                if input.inputs_ok {
                    dq[j] =
                        self.aided[j].step(&p.aided_velocity, q[j], input.accel_rad_s2(j), dq[j]);
                } else {
                    self.aided[j] = AidedVelocity::new();
                }
            }
        }
        let (ndob_force_n, ndob_force_valid) = self.step_ndob(p, input, &q, &dq, frames);
        let mut out = if let Some(ap) = &p.admittance {
            self.step_admittance(p, ap, input, q, dq)
        } else if p.robust_enabled {
            self.step_robust(p, input, q, dq, frames)
        } else {
            ForceOutput::default()
        };
        out.ndob_force_n = ndob_force_n;
        out.ndob_force_valid = ndob_force_valid;
        out
    }

    /// Step 9, the NDOB on the velocity `dq` of step 1: its force and whether it is valid.
    fn step_ndob(
        &mut self,
        p: &ForceParams,
        input: &ForceInput,
        q: &JointVector,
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
        let torque_nm = input.vector(joints(p), |e| e.torque_nm);
        let o = state.step_with_frames(np, q, dq, &torque_nm, frames);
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
        q: JointVector,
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
                    q,
                    dq,
                    torque_nm: input.vector(joints(p), |e| e.torque_nm),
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

    /// Steps 2–8: the acceleration source, the assist plan, the robust estimator on `q` and
    /// the velocity `dq` of step 1, the load weight and the assist command.
    fn step_robust(
        &mut self,
        p: &ForceParams,
        input: &ForceInput,
        q: JointVector,
        dq: JointVector,
        frames: Option<&LinkFrames>,
    ) -> ForceOutput {
        let nd = self.numdiff.step(&p.numdiff, &dq);
        let ddq = match p.acceleration {
            AccelSource::Numdiff => nd,
            AccelSource::Hodo => input.vector(joints(p), |e| e.hodo),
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
mod tests;
