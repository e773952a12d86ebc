//! The scenario's inputs to the plant: the desired trajectory, the human's pushes (seeded,
//! smooth, random onsets, durations, amplitudes, signs and carriers), the disturbance
//! accelerations and the force at the end effector.

use super::{streams, Engine};
use crate::plant::PlantInputs;
use crate::scenario::ScenarioSpec;
use crate::sensors::Stream;
use core::f64::consts::{PI, TAU};
use hodo_model::{JointVector, MAX_JOINTS};

/// Most simultaneous human pushes per joint (a push that finds them all active is not started).
const MAX_PUSHES: usize = 4;

#[derive(Debug, Clone, Copy, Default)]
struct Push {
    active: bool,
    t0: f64,
    dur: f64,
    amp: f64,
    freq: f64,
    phase: f64,
}

#[derive(Debug, Clone)]
pub(super) struct Human {
    enabled: bool,
    n: usize,
    amplitude: [f64; MAX_JOINTS],
    mean_interval: f64,
    dur: [f64; 2],
    fmax: f64,
    next_onset: [f64; MAX_JOINTS],
    pushes: [[Push; MAX_PUSHES]; MAX_JOINTS],
    rng: Stream,
}

impl Human {
    pub(super) fn new(spec: &ScenarioSpec, n: usize, seed: u64) -> Self {
        let h = &spec.human;
        let mut rng = Stream::new(seed, streams::HUMAN);
        let mut amplitude = [0.0; MAX_JOINTS];
        for (i, a) in amplitude.iter_mut().enumerate().take(n) {
            *a = h.amplitude_nm.get(i).copied().unwrap_or(0.0);
        }
        let mut next_onset = [f64::INFINITY; MAX_JOINTS];
        if h.enabled {
            for o in next_onset.iter_mut().take(n) {
                // First push after a short settling time.
                *o = 0.5 + h.mean_interval_s * -(1.0 - rng.uniform()).ln();
            }
        }
        Self {
            enabled: h.enabled,
            n,
            amplitude,
            mean_interval: h.mean_interval_s,
            dur: h.duration_s,
            fmax: h.max_freq_hz,
            next_onset,
            pushes: [[Push::default(); MAX_PUSHES]; MAX_JOINTS],
            rng,
        }
    }

    /// Human joint torques at `t` (must be called with non-decreasing `t`).
    fn torque(&mut self, t: f64) -> JointVector {
        let mut tau = JointVector::zeros();
        if !self.enabled {
            return tau;
        }
        for j in 0..self.n {
            while t >= self.next_onset[j] {
                let t0 = self.next_onset[j];
                let dur = self.rng.range(self.dur[0], self.dur[1]);
                let amp = self.amplitude[j]
                    * self.rng.range(0.3, 1.0)
                    * if self.rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                let fc_max = (self.fmax - 2.0 / dur).max(0.0);
                let freq = if self.rng.uniform() < 0.5 {
                    0.0
                } else {
                    self.rng.range(0.0, fc_max)
                };
                let phase = self.rng.range(0.0, TAU);
                if let Some(slot) = self.pushes[j].iter_mut().find(|p| !p.active) {
                    *slot = Push {
                        active: true,
                        t0,
                        dur,
                        amp,
                        freq,
                        phase,
                    };
                }
                self.next_onset[j] = t0 + self.mean_interval * -(1.0 - self.rng.uniform()).ln();
            }
            for p in self.pushes[j].iter_mut().filter(|p| p.active) {
                let s = t - p.t0;
                if s >= p.dur {
                    p.active = false;
                    continue;
                }
                let env = (PI * s / p.dur).sin();
                let carrier = if p.freq > 0.0 {
                    (TAU * p.freq * s + p.phase).cos()
                } else {
                    1.0
                };
                tau[j] += p.amp * env * env * carrier;
            }
        }
        tau
    }
}

impl Engine {
    /// Desired trajectory `(q_d, q̇_d, q̈_d)` at `t`.
    pub fn desired(&self, t: f64) -> (JointVector, JointVector, JointVector) {
        if let Some(p) = &self.program {
            return p.eval(t);
        }
        let tr = &self.spec.trajectory;
        let mut q = self.q0;
        let mut dq = JointVector::zeros();
        let mut ddq = JointVector::zeros();
        let w = TAU / tr.lift_period_s;
        for &j in &tr.lift_joints {
            let i = j - 1;
            let a = tr.lift_amplitude_rad / 2.0;
            q[i] += a * (1.0 - (w * t).cos());
            dq[i] = a * w * (w * t).sin();
            ddq[i] = a * w * w * (w * t).cos();
        }
        (q, dq, ddq)
    }

    /// The disturbance acceleration of the scenario at `t` (rad/s², per joint): sines and
    /// linear chirps.
    pub(super) fn disturbance(&self, t: f64) -> JointVector {
        let mut d = JointVector::zeros();
        for s in &self.spec.disturbance.sines {
            d[s.joint - 1] += s.amplitude_radps2 * (TAU * s.freq_hz * t + s.phase_rad).sin();
        }
        for c in &self.spec.disturbance.chirps {
            let k = (c.f1_hz - c.f0_hz) / c.sweep_s;
            let phase = if t <= c.sweep_s {
                c.f0_hz * t + 0.5 * k * t * t
            } else {
                c.f0_hz * c.sweep_s + 0.5 * k * c.sweep_s * c.sweep_s + c.f1_hz * (t - c.sweep_s)
            };
            d[c.joint - 1] += c.amplitude_radps2 * (TAU * phase).sin();
        }
        d
    }

    /// The external force at the end effector at `t` (N): the scenario's sinusoid plus the
    /// operator's force of this sample.
    pub(super) fn force(&self, t: f64) -> [f64; 2] {
        let f = &self.spec.force;
        let w = TAU * f.freq_hz * t;
        let mut out = [f.fx_amplitude_n * w.cos(), f.fy_amplitude_n * w.sin()];
        if self.operator.is_some() {
            out[0] += self.operator_out.force_n[0];
            out[1] += self.operator_out.force_n[1];
        }
        out
    }

    /// External inputs at `t` (advances the human generator; call with non-decreasing `t`).
    pub(super) fn inputs(&mut self, t: f64) -> PlantInputs {
        let attached = self.program.as_ref().map_or(0.0, |p| p.payload_at(t));
        self.plant.dynamics.payload_kg = self.spec.load.mass_kg(t) + attached;
        // The lab's controller knows the payload it attached.
        self.controller.nominal.payload_kg = self.spec.load.nominal_kg + attached;
        let mut tau_ext = self.human.torque(t);
        let f = self.force(t);
        if f[0] != 0.0 || f[1] != 0.0 {
            let j = self
                .plant
                .dynamics
                .jacobian(&self.plant.dynamics.trig(&self.state.q));
            tau_ext += j.transpose() * nalgebra::Vector2::new(f[0], f[1]);
        }
        PlantInputs {
            motor_torque_nm: JointVector::zeros(),
            tau_ext_nm: tau_ext,
            disturbance_radps2: self.disturbance(t),
        }
    }
}
