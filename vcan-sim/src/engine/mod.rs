//! The numerical engine: plant + scenario inputs + sensor models, one 1 kHz sample at a time,
//! without frames (so that it can be tested without the DBC codec). [`super::Simulator`] turns
//! its [`SensorSample`]s into frames.
//!
//! Timing: sample `k` is taken at `t_k = k · 1 ms`. [`Engine::step_sample`] first evaluates the
//! plant at `t_k` (truth, sensor readings), then integrates to `t_{k+1}` with `internal_hz/1000`
//! RK4 sub-steps. The accelerometer's high-pass and vibration mode are advanced at every
//! sub-step with the proper acceleration at the sub-step's start.

use super::plant::{
    Controller, ControllerParams, Dynamics, Plant, PlantInputs, PlantState, SeaParams,
};
use super::scenario::{robot_joints, DriveMode, Robot, ScenarioSpec};
use super::sensors::{AccelParams, EncoderParams, HighPass, Stream, VibrationMode};
use super::{SimError, TruthSample};
use crate::operator::{Operator, OperatorOutput, OperatorParams};
use core::f64::consts::TAU;
use hodo_estimation::model::{ChainModel, JointVector, LinkParams, MAX_JOINTS};
use inputs::Human;

mod inputs;

/// Sample period (s).
pub const DT_S: f64 = 1e-3;
/// Largest voltage the DBC accelerometer signals carry (V).
pub const ACCEL_RAIL_V: f64 = 6.5534;

/// Stream numbers of the seeded RNG (one independent stream per purpose).
pub mod streams {
    /// Encoder noise.
    pub const ENCODER: u64 = 1;
    /// Accelerometer noise and vibration excitation.
    pub const ACCEL: u64 = 2;
    /// Human pushes.
    pub const HUMAN: u64 = 3;
    /// Bus timing jitter.
    pub const TIMING: u64 = 4;
    /// Faults.
    pub const FAULTS: u64 = 5;
}

/// The raw sensor readings of one sample (what the sensor nodes would put in their frames).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSample {
    /// Number of joints.
    pub joints: usize,
    /// Sample index.
    pub index: u64,
    /// Motor-side encoder counts.
    pub motor_count: [u32; MAX_JOINTS],
    /// Link-side encoder counts.
    pub link_count: [u32; MAX_JOINTS],
    /// Encoder Warning bits (motor, link).
    pub encoder_warning: [[bool; 2]; MAX_JOINTS],
    /// Accelerometer voltages per link [X, Y, Z] (V), clamped to the ADC rail.
    pub accel_volts: [[f64; 3]; MAX_JOINTS],
    /// Overload per axis (the value hit the rail).
    pub accel_overload: [[bool; 3]; MAX_JOINTS],
    /// Accelerometer input before the high-pass (proper acceleration + vibration, m/s²), for tests.
    pub accel_input_mps2: [[f64; 3]; MAX_JOINTS],
}

/// The numerical engine.
#[derive(Debug, Clone)]
pub struct Engine {
    spec: ScenarioSpec,
    n: usize,
    plant: Plant,
    controller: Controller,
    state: PlantState,
    k: u64,
    substeps: u32,
    h: f64,
    human: Human,
    motor_enc: [EncoderParams; MAX_JOINTS],
    link_enc: [EncoderParams; MAX_JOINTS],
    accel: [AccelParams; MAX_JOINTS],
    hp: [[HighPass; 3]; MAX_JOINTS],
    vib: [VibrationMode; MAX_JOINTS],
    enc_rng: Stream,
    acc_rng: Stream,
    enc_sigma: f64,
    q0: JointVector,
    /// Extra motor torque (assist commands), N·m; in [`DriveMode::Torque`] the desired joint torque.
    pub assist_torque_nm: JointVector,
    /// A fresh, active assist command is present (set by the simulator each sample).
    pub assist_active: bool,
    /// Torque-mode hold torque: the elastic torque of the initial equilibrium (N·m).
    hold_torque_nm: JointVector,
    /// The emulated operator (parameters, state) and its output of the current sample.
    operator: Option<(OperatorParams, Operator)>,
    operator_out: OperatorOutput,
    /// The interval after the last sample, until [`Engine::finish_interval`].
    pending: Option<Pending>,
}

/// The first RK4 stage of the interval after a sample, kept until the interval is integrated.
#[derive(Debug, Clone, Copy)]
struct Pending {
    t_k: f64,
    inp: PlantInputs,
    k1: PlantState,
    tau_d: JointVector,
    vib_excite: [f64; MAX_JOINTS],
}

fn arr3<T: Copy + Default>(v: &[T], n: usize) -> [T; MAX_JOINTS] {
    let mut a = [T::default(); MAX_JOINTS];
    for (i, x) in v.iter().take(n.min(MAX_JOINTS)).enumerate() {
        a[i] = *x;
    }
    a
}

impl Engine {
    /// Build from a validated spec.
    pub fn new(spec: &ScenarioSpec, seed: u64) -> Result<Self, SimError> {
        super::scenario::validate(spec)
            .map_err(|(_, what)| SimError::Setup(format!("scenario `{}`: {what}", spec.name)))?;
        let n = robot_joints(spec.robot);
        let nominal_model = match spec.robot {
            Robot::Rehab3link => ChainModel::rehab_3link(),
            Robot::SingleJoint => ChainModel::single_joint_sec4(),
            Robot::Arm2link => ChainModel::arm_2link_paper2(),
        };
        let p = &spec.plant;
        let true_links: Vec<LinkParams> = nominal_model
            .links()
            .iter()
            .enumerate()
            .map(|(i, l)| LinkParams {
                mass_kg: l.mass_kg * p.mass_scale,
                inertia_kgm2: l.inertia_kgm2 * p.mass_scale,
                viscous_nms: p
                    .link_viscous_nms
                    .get(i)
                    .copied()
                    .unwrap_or(l.viscous_nms * p.friction_scale),
                coulomb_nm: p
                    .link_coulomb_nm
                    .get(i)
                    .copied()
                    .unwrap_or(l.coulomb_nm * p.friction_scale),
                ..*l
            })
            .collect();
        let true_model =
            ChainModel::new(&true_links, nominal_model.gravity(), spec.load.mass_kg(0.0))
                .map_err(|e| SimError::Setup(format!("true model: {e}")))?;
        let sea = SeaParams {
            stiffness_nm_per_rad: arr3(&p.stiffness_nm_per_rad, n),
            torque_offset_nm: arr3(&p.torque_offset_nm, n),
            motor_inertia_kgm2: arr3(&p.motor_inertia_kgm2, n),
            motor_damping_nms: arr3(&p.motor_damping_nms, n),
            motor_coulomb_nm: arr3(&p.motor_coulomb_nm, n),
            gear_ratio: arr3(&p.gear_ratio, n),
        };
        let plant = Plant {
            dynamics: Dynamics::new(&true_model),
            sea,
        };
        let controller = Controller {
            nominal: Dynamics::new(&nominal_model.with_payload_kg(spec.load.nominal_kg)),
            params: ControllerParams {
                // In torque mode the motor loop always runs (it delivers the commanded torque).
                enabled: p.link_bandwidth_hz > 0.0 || p.drive == DriveMode::Torque,
                link_omega_radps: TAU * p.link_bandwidth_hz,
                link_zeta: 0.9,
                motor_omega_radps: TAU * p.motor_bandwidth_hz,
                motor_zeta: 0.7,
            },
            sea,
        };
        let q0 = JointVector::from_iterator(arr3(&spec.trajectory.q0_rad, n));
        let state = plant.equilibrium(&q0, &JointVector::zeros());
        let se = &spec.sensors;
        let mut motor_enc = [EncoderParams {
            resolution: se.encoder_resolution,
            zero_offset: 0,
            direction: 1,
        }; MAX_JOINTS];
        let mut link_enc = motor_enc;
        for i in 0..n {
            motor_enc[i].zero_offset = se.motor_zero_offset[i];
            motor_enc[i].direction = se.motor_direction[i];
            link_enc[i].zero_offset = se.link_zero_offset[i];
            link_enc[i].direction = se.link_direction[i];
        }
        let mut accel = [AccelParams {
            radius_m: 0.0,
            sensitivity_mv_per_g: [1.0; 3],
            gain: se.accel_gain,
        }; MAX_JOINTS];
        for (i, a) in accel.iter_mut().enumerate().take(n) {
            a.radius_m = se.accel_radius_m[i];
            a.sensitivity_mv_per_g = se.accel_sensitivity_mv_per_g[i];
        }
        let operator = if spec.operator.enabled {
            let o = &spec.operator;
            let params = OperatorParams::new(
                o.setpoint_m,
                o.kd_n_per_m,
                o.td_s,
                o.tpl_s,
                o.saturation_n,
                DT_S,
            )
            .map_err(|e| SimError::Setup(format!("scenario `{}`: operator: {e}", spec.name)))?;
            Some((params, Operator::new()))
        } else {
            None
        };
        let substeps = p.internal_hz / 1000;
        let h = DT_S / substeps as f64;
        let mut e = Self {
            spec: spec.clone(),
            n,
            plant,
            controller,
            state,
            k: 0,
            substeps,
            h,
            human: Human::new(spec, n, seed),
            motor_enc,
            link_enc,
            accel,
            hp: [[HighPass::default(); 3]; MAX_JOINTS],
            vib: [VibrationMode::default(); MAX_JOINTS],
            enc_rng: Stream::new(seed, streams::ENCODER),
            acc_rng: Stream::new(seed, streams::ACCEL),
            enc_sigma: se.encoder_noise_rad * 0.5f64.sqrt(),
            q0,
            assist_torque_nm: JointVector::zeros(),
            assist_active: false,
            hold_torque_nm: JointVector::zeros(),
            operator,
            operator_out: OperatorOutput::default(),
            pending: None,
        };
        e.hold_torque_nm = e.plant.elastic_torque(&e.state);
        // The piezo filters start settled on the initial (static) proper acceleration.
        let inp = e.inputs(0.0);
        let ddq = e.plant.link_accel(&e.state, &inp);
        let trig = e.plant.dynamics.trig(&e.state.q);
        let kin = e.plant.dynamics.kinematics(&trig, &e.state.dq, &ddq, true);
        for i in 0..n {
            let a = kin.point_proper_accel(i, e.accel[i].radius_m);
            let f = se.vibration_hz.get(i).copied().unwrap_or(0.0);
            e.vib[i] = VibrationMode::new(f, se.vibration_zeta, se.vibration_coupling, a[0]);
            e.hp[i] = [
                HighPass::new(se.accel_tau_d_s, h, a[0]),
                HighPass::new(se.accel_tau_d_s, h, a[1]),
                HighPass::new(se.accel_tau_d_s, h, 0.0),
            ];
        }
        Ok(e)
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }
    /// The scenario.
    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }
    /// Internal steps per 1 kHz sample.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }
    /// Index of the next sample.
    pub fn sample_index(&self) -> u64 {
        self.k
    }
    /// The plant state (true).
    pub fn state(&self) -> &PlantState {
        &self.state
    }
    /// The true plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
    /// Encoder calibrations (motor, link).
    pub fn encoders(&self) -> ([EncoderParams; MAX_JOINTS], [EncoderParams; MAX_JOINTS]) {
        (self.motor_enc, self.link_enc)
    }
    /// Accelerometer calibrations.
    pub fn accelerometers(&self) -> [AccelParams; MAX_JOINTS] {
        self.accel
    }

    /// The operator's output of the last sample (`None` without an operator).
    pub fn operator_output(&self) -> Option<OperatorOutput> {
        self.operator.map(|_| self.operator_out)
    }

    /// True end-effector position (m) of the current state.
    pub fn end_effector_m(&self) -> [f64; 2] {
        let d = &self.plant.dynamics;
        let tr = d.trig(&self.state.q);
        let len = d.lengths();
        let mut p = [0.0; 2];
        for (l, u) in len.iter().zip(&tr.u).take(self.n) {
            p[0] += l * u.x;
            p[1] += l * u.y;
        }
        p
    }

    /// Take sample `k` at `t_k` and integrate to `t_{k+1}` (with the current assist command
    /// held over the interval).
    pub fn step_sample(&mut self) -> (TruthSample, SensorSample) {
        let out = self.take_sample();
        let a = (self.assist_torque_nm, self.assist_active);
        self.finish_interval(|_| a);
        out
    }

    /// Take sample `k` at `t_k`: the truth and sensor readings of the state at `t_k`, and the
    /// first RK4 stage of the interval `[t_k, t_{k+1})` (with the assist command in
    /// [`Engine::assist_torque_nm`] / [`Engine::assist_active`] at `t_k`). The interval itself is
    /// integrated by [`Engine::finish_interval`] (called by [`Engine::step_sample`], or by the
    /// simulator once it knows the commands that arrived during the interval). A pending
    /// interval is finished first (with the current command).
    pub fn take_sample(&mut self) -> (TruthSample, SensorSample) {
        if self.pending.is_some() {
            let a = (self.assist_torque_nm, self.assist_active);
            self.finish_interval(|_| a);
        }
        let n = self.n;
        let t_k = self.k as f64 * DT_S;
        let mut sample = SensorSample {
            joints: n,
            index: self.k,
            ..SensorSample::default()
        };
        let se_noise = self.spec.sensors.accel_noise_mps2;
        let vib_w = self.spec.sensors.vibration_excitation_mps2;
        let mut tau_d = JointVector::zeros();
        // The operator looks at the load at the sample instant; its force is held over the sample.
        if let Some((params, mut op)) = self.operator {
            self.operator_out = op.step(&params, self.end_effector_m());
            self.operator = Some((params, op));
        }
        // White excitation of the structural modes: drawn per sample, held over its sub-steps.
        let mut vib_excite = [0.0; MAX_JOINTS];
        if vib_w > 0.0 {
            for w in vib_excite.iter_mut().take(n) {
                *w = vib_w * self.acc_rng.normal();
            }
        }
        let (inp, k1) = self.substep_stage(0, t_k, &mut tau_d, &vib_excite, Some(&mut sample));
        let truth = TruthSample {
            t_s: t_k,
            joints: n,
            q: arr3(self.state.q.as_slice(), n),
            dq: arr3(self.state.dq.as_slice(), n),
            ddq: arr3(k1.dq.as_slice(), n),
            tau: arr3(self.plant.elastic_torque(&self.state).as_slice(), n),
            tau_ext: arr3(inp.tau_ext_nm.as_slice(), n),
            force_n: self.force(t_k),
            mass_kg: self.plant.dynamics.payload_kg,
            counter: (self.k % 256) as u8,
        };
        self.read_sensors(&mut sample, se_noise);
        self.pending = Some(Pending {
            t_k,
            inp,
            k1,
            tau_d,
            vib_excite,
        });
        self.k += 1;
        (truth, sample)
    }

    /// Integrate the interval of the last [`Engine::take_sample`] to the next sample instant.
    /// `assist_at(j)` gives the assist command `(torque, active)` in effect from sub-step `j`
    /// (`1..internal_hz/1000`; sub-step 0 used the command at the sample instant). No-op
    /// without a pending interval.
    pub fn finish_interval(&mut self, mut assist_at: impl FnMut(u32) -> (JointVector, bool)) {
        let Some(p) = self.pending.take() else { return };
        self.state = self.plant.rk4_with_k1(&self.state, &p.k1, &p.inp, self.h);
        let mut tau_d = p.tau_d;
        for j in 1..self.substeps {
            let (torque, active) = assist_at(j);
            self.assist_torque_nm = torque;
            self.assist_active = active;
            let t = p.t_k + j as f64 * self.h;
            let (inp, k1) = self.substep_stage(j, t, &mut tau_d, &p.vib_excite, None);
            self.state = self.plant.rk4_with_k1(&self.state, &k1, &inp, self.h);
        }
    }

    /// Inputs and first RK4 stage of sub-step `j` at `t`; advances the accelerometer filters.
    #[inline]
    fn substep_stage(
        &mut self,
        j: u32,
        t: f64,
        tau_d: &mut JointVector,
        vib_excite: &[f64; MAX_JOINTS],
        sample: Option<&mut SensorSample>,
    ) -> (PlantInputs, PlantState) {
        let n = self.n;
        let mut inp = self.inputs(t);
        let trig = self.plant.dynamics.trig(&self.state.q);
        if self.spec.plant.drive == DriveMode::Torque {
            // Joint-torque drive: the command is the desired spring torque (hold otherwise).
            *tau_d = if self.assist_active {
                self.assist_torque_nm
            } else {
                self.hold_torque_nm
            };
            inp.motor_torque_nm = self.controller.motor_torque(&self.state, tau_d);
        } else {
            if j == 0 {
                let (qd, dqd, ddqd) = self.desired(t);
                // Trig depends on q only, so the nominal model shares it.
                *tau_d = self
                    .controller
                    .desired_torque(&trig, &self.state, &qd, &dqd, &ddqd);
            }
            inp.motor_torque_nm =
                self.controller.motor_torque(&self.state, tau_d) + self.assist_torque_nm;
        }
        let k1 = self.plant.derivative_trig(&trig, &self.state, &inp);
        // Accelerometers see the proper acceleration at this instant.
        let kin = self
            .plant
            .dynamics
            .kinematics(&trig, &self.state.dq, &k1.dq, true);
        let mut sample = sample;
        for i in 0..n {
            let a = kin.point_proper_accel(i, self.accel[i].radius_m);
            let v = self.vib[i].step(self.h, a[0], vib_excite[i]);
            let input = [a[0] + v, a[1] + 0.5 * v, 0.0];
            for ax in 0..3 {
                self.hp[i][ax].step(input[ax]);
            }
            if let Some(s) = sample.as_deref_mut() {
                s.accel_input_mps2[i] = input;
            }
        }
        (inp, k1)
    }

    fn read_sensors(&mut self, sample: &mut SensorSample, noise: f64) {
        let warn_p = self.spec.sensors.encoder_warning_rate;
        for i in 0..self.n {
            let ratio = self.plant.sea.gear_ratio[i];
            let nm = self.enc_sigma * self.enc_rng.normal();
            let nl = self.enc_sigma * self.enc_rng.normal();
            sample.motor_count[i] = self.motor_enc[i].count(ratio * self.state.theta_m[i] + nm);
            sample.link_count[i] = self.link_enc[i].count(self.state.q[i] + nl);
            sample.encoder_warning[i] = [self.enc_rng.chance(warn_p), self.enc_rng.chance(warn_p)];
            for ax in 0..3 {
                let a = self.hp[i][ax].output() + noise * self.acc_rng.normal();
                let v = self.accel[i].volts(ax, a);
                let over = !(v.abs() <= ACCEL_RAIL_V);
                sample.accel_volts[i][ax] = if over { ACCEL_RAIL_V.copysign(v) } else { v };
                sample.accel_overload[i][ax] = over;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::builtin_spec;

    fn run(name: &str, seconds: f64, seed: u64) -> (Engine, Vec<TruthSample>, Vec<SensorSample>) {
        let spec = builtin_spec(name).expect("builtin");
        let mut e = Engine::new(&spec, seed).expect("engine");
        let n = (seconds / DT_S) as usize;
        let mut t = Vec::with_capacity(n);
        let mut s = Vec::with_capacity(n);
        for _ in 0..n {
            let (a, b) = e.step_sample();
            t.push(a);
            s.push(b);
        }
        (e, t, s)
    }

    #[test]
    fn case1_tracks_the_lifting_motion() {
        let (e, truth, _) = run("case1", 8.0, 1);
        let mut worst: f64 = 0.0;
        for tr in truth.iter().skip(500) {
            let (qd, _, _) = e.desired(tr.t_s);
            for i in 0..3 {
                worst = worst.max((tr.q[i] - qd[i]).abs());
            }
        }
        // A 3 Hz link loop with a 5 % mass mismatch and friction: a few hundredths of a rad.
        assert!(worst < 0.05, "tracking error {worst} rad");
        // Joint 2 really moves by ~1 rad.
        let q2: Vec<f64> = truth.iter().map(|t| t.q[1]).collect();
        let span = q2.iter().cloned().fold(f64::MIN, f64::max)
            - q2.iter().cloned().fold(f64::MAX, f64::min);
        assert!((span - 1.0).abs() < 0.05, "span {span}");
        // ddq is consistent with a finite difference of dq.
        let mut err: f64 = 0.0;
        for w in truth.windows(3).skip(100) {
            let fd = (w[2].dq[1] - w[0].dq[1]) / (2.0 * DT_S);
            err = err.max((fd - w[1].ddq[1]).abs());
        }
        assert!(err < 0.05 * 1.3 + 0.05, "ddq vs finite difference {err}");
    }

    #[test]
    fn passive_single_joint_conserves_energy() {
        // Drive off, no friction, no disturbance: elastic + rigid-body energy is conserved by RK4.
        let mut spec = builtin_spec("chirp").expect("chirp");
        spec.disturbance.chirps.clear();
        spec.plant.motor_damping_nms = vec![0.0];
        spec.plant.motor_coulomb_nm = vec![0.0];
        spec.trajectory.q0_rad = vec![0.8];
        let mut e = Engine::new(&spec, 1).expect("engine");
        // Start away from equilibrium: released from 0.8 rad with the spring unloaded.
        e.state.theta_m = e.state.q;
        let energy = |e: &Engine| {
            let model = ChainModel::single_joint_sec4();
            let s = e.state;
            let k = e.plant.sea.stiffness_nm_per_rad[0];
            model.energy(&s.q, &s.dq)
                + 0.5 * e.plant.sea.motor_inertia_kgm2[0] * s.dtheta_m[0] * s.dtheta_m[0]
                + 0.5 * k * (s.theta_m[0] - s.q[0]).powi(2)
        };
        let e0 = energy(&e);
        for _ in 0..3000 {
            e.step_sample();
        }
        let e1 = energy(&e);
        assert!(
            e.state.q[0].abs() > 0.1 || e.state.dq[0].abs() > 0.1,
            "it swings"
        );
        assert!(
            (e1 - e0).abs() < 1e-6 * e0.abs().max(1.0),
            "energy drift {e0} -> {e1}"
        );
    }

    #[test]
    fn encoder_noise_statistics() {
        // Hold still (case1 at t < 0 is not available, so use chirp without disturbance).
        let mut spec = builtin_spec("chirp").expect("chirp");
        spec.disturbance.chirps.clear();
        let mut e = Engine::new(&spec, 9).expect("engine");
        let enc = e.encoders().1[0];
        let quantum = TAU / enc.resolution as f64;
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        let n = 20_000;
        let mut distinct = std::collections::BTreeSet::new();
        for _ in 0..n {
            let (truth, s) = e.step_sample();
            let err = enc.angle(s.link_count[0]) - truth.q[0];
            assert!(err.abs() < quantum * 0.5 + 6.0 * 1.851e-5, "err {err}");
            sum += err;
            sum2 += err * err;
            distinct.insert(s.link_count[0]);
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        // Quantization (q²/12) plus Gaussian noise of σ² = (2.618e-5)² · 0.5.
        let expect = quantum * quantum / 12.0 + 2.618e-5f64.powi(2) * 0.5;
        assert!(
            (var / expect - 1.0).abs() < 0.15,
            "var {var} expect {expect}"
        );
        assert!(distinct.len() >= 3, "noise dithers the count: {distinct:?}");
    }

    #[test]
    fn accelerometer_shows_no_gravity_and_matches_tangential_accel() {
        let (e, truth, s) = run("case1", 6.0, 3);
        let acc = e.accelerometers();
        // At start the piezo reads ≈ 0 despite gravity (no DC response).
        let v0 = acc[1].accel(0, s[0].accel_volts[1][0]);
        assert!(v0.abs() < 0.2, "{v0}");
        // The input of link 2's X axis is the proper tangential acceleration: at rest it is the
        // projection of +g on u⊥(θ2).
        let th2 = truth[0].q[0] + truth[0].q[1];
        let g = hodo_estimation::model::STANDARD_GRAVITY;
        assert!(
            (s[0].accel_input_mps2[1][0] - g * th2.cos()).abs() < 0.05,
            "{} vs {}",
            s[0].accel_input_mps2[1][0],
            g * th2.cos()
        );
    }

    #[test]
    fn accelerometer_input_matches_the_sensors_md_formula() {
        // a_t,i = Σ_{k≤i} (Σ_{j=k}^{i−1} l_j cos(θ_i − θ_j) + r_i) q̈_k + Σ_{j<i} l_j ω_j² sin(θ_i − θ_j)
        //         + r_i·0 (centripetal is radial) + g cos θ_i (gravity (0, −g), proper acceleration)
        let mut spec = builtin_spec("case2").expect("case2");
        spec.sensors.vibration_coupling = 0.0;
        let mut e = Engine::new(&spec, 8).expect("engine");
        let l = [0.40, 0.38, 0.20];
        let r = [0.25, 0.22, 0.12];
        let g = hodo_estimation::model::STANDARD_GRAVITY;
        let mut worst: f64 = 0.0;
        for _ in 0..3000 {
            let (t, s) = e.step_sample();
            let mut th = [0.0; 3];
            let mut om = [0.0; 3];
            let (mut a, mut w) = (0.0, 0.0);
            for i in 0..3 {
                a += t.q[i];
                w += t.dq[i];
                th[i] = a;
                om[i] = w;
            }
            for i in 0..3 {
                let mut at = g * th[i].cos();
                for k in 0..=i {
                    let mut c = r[i];
                    for j in k..i {
                        c += l[j] * (th[i] - th[j]).cos();
                    }
                    at += c * t.ddq[k];
                }
                for j in 0..i {
                    at += l[j] * om[j] * om[j] * (th[i] - th[j]).sin();
                }
                worst = worst.max((at - s.accel_input_mps2[i][0]).abs());
            }
        }
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn case2_has_band_limited_human_torques() {
        let (_, truth, _) = run("case2", 20.0, 5);
        let tau2: Vec<f64> = truth.iter().map(|t| t.tau_ext[1]).collect();
        let peak = tau2.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        assert!(peak > 1.0 && peak < 12.0, "peak {peak}");
        // Energy above 10 Hz is small: compare the second difference with the signal.
        let d2: f64 = tau2
            .windows(3)
            .map(|w| (w[2] - 2.0 * w[1] + w[0]).powi(2))
            .sum::<f64>();
        let e: f64 = tau2.iter().map(|x| x * x).sum::<f64>();
        // For content ≤ 8 Hz: |2 − 2cos(2π·8·1e-3)|² ≈ 6.3e-5.
        assert!(d2 / e < 1e-4, "{}", d2 / e);
        // Different seeds give different pushes; same seed the same.
        let (_, t1, _) = run("case2", 3.0, 5);
        let (_, t2, _) = run("case2", 3.0, 6);
        assert_eq!(t1, truth[..3000].to_vec());
        assert_ne!(t1, t2);
    }

    #[test]
    fn comanip_operator_pushes_the_load_towards_the_set_point() {
        // No commands: the torque drive holds zero torque (horizontal arm); the operator alone
        // moves the load from (1.02, 0.42) m towards (0.5, 0.5) m against the joint friction.
        let (e, truth, _) = run("comanip", 3.0, 1);
        let x = e.end_effector_m();
        assert!(
            ((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt() < 0.05,
            "{x:?}"
        );
        // The first sample: the 0.52 m error through the operator's lead saturates x at −250 N.
        assert_eq!(truth[0].force_n[0], -250.0);
        let f = e.operator_output().expect("operator");
        assert!(f.force_n[0].abs() < 250.0 && !f.saturated[0]);
    }

    #[test]
    fn torque_drive_delivers_the_commanded_joint_torque() {
        // load3 with a command of the hold torque plus 5 N·m on joint 3. Once the deflection
        // loop has settled (≈ 3 ms at √((k_s + K_p,m)/B) ≈ 1460 rad/s, ζ = 0.7) the spring
        // delivers the command up to the reflected motor inertia, τ_s = τ_d − k_s/(k_s + K_p,m)·B q̈.
        let spec = builtin_spec("load3").expect("load3");
        let mut e = Engine::new(&spec, 1).expect("engine");
        let hold = e.plant.elastic_torque(&e.state);
        let cmd = hold + JointVector::new(0.0, 0.0, 5.0);
        e.assist_torque_nm = cmd;
        e.assist_active = true;
        let b = spec.plant.motor_inertia_kgm2[0];
        let kpm = b * (TAU * spec.plant.motor_bandwidth_hz).powi(2);
        let ks = spec.plant.stiffness_nm_per_rad[0];
        let mut worst: f64 = 0.0;
        for k in 0..30 {
            let tr = e.step_sample().0;
            if k >= 10 {
                for i in 0..3 {
                    worst =
                        worst.max((tr.tau[i] - (cmd[i] - ks / (ks + kpm) * b * tr.ddq[i])).abs());
                }
            }
        }
        assert!(worst < 0.05, "{worst}");
    }

    #[test]
    fn load_scenario_mass_and_force() {
        let (_, truth, _) = run("load", 2.0, 1);
        for tr in truth.iter().step_by(97) {
            let m = 40.0 * (-tr.t_s / 2.0).exp() + 10.0;
            assert!((tr.mass_kg - m).abs() < 1e-9);
            assert!((tr.force_n[0] - 10.0 * (TAU * tr.t_s).cos()).abs() < 1e-9);
            assert!((tr.force_n[1] - 10.0 * (TAU * tr.t_s).sin()).abs() < 1e-9);
            assert!(
                tr.q[0].is_finite() && (tr.q[0] - 0.5).abs() < 0.2,
                "holds: {}",
                tr.q[0]
            );
        }
    }
}
