//! The sampled estimation loop of the assist as it runs: plant, delays, the configured velocity
//! and acceleration sources, the `τ_lin = M_R q̈_meas` feedback, the estimator and the command's
//! delay, per Cartesian channel. Runs once at start-up (`check-config`, config validation), so
//! it may allocate.
//!
//! # Model (per channel, sample period `dt`, linear)
//! The robot's task-space inertia `Λ = (J M_R⁻¹ Jᵀ)⁻¹` (kg) and the load `m` (kg) move under the
//! robot's force; with `τ = τ_lin + Jᵀ F̂`, `τ_lin = M_R q̈_meas + D_R` (`D_R` cancels, the
//! Coriolis and `J̇` terms are neglected: small at assist speeds), the task space obeys
//!
//! `(Λ + m) p̈(t) = f(t)`,  `f_k = Λ w_k + F̂_k`  (N),
//!
//! where `w_k` is the acceleration source (m/s², as the estimator's `η^(p)`) and `F̂_k = −Σ_{i<p}
//! K_i η^(i)_k − K_p w_k` with the chain of [`super::robust`] (update, then output). `f_k` is
//! computed from the samples at `k·dt` and takes effect `D = command_delay_s` later (sensor
//! frames, computation, the bus; `0 < D`), held until the next one takes effect (ZOH): with
//! `D = n dt + δ`, `0 < δ ≤ dt`, the force `f_{k−n−1}` acts over `[k dt, k dt + δ)` and `f_{k−n}`
//! over `[k dt + δ, (k+1) dt)`; the double integrator is propagated exactly over both pieces.
//!
//! Sensors (noise-free, so the model gives the loop's poles):
//! - position `y_k = p(k dt)`; acceleration `a_k = p̈(k dt)` (the force in effect at the sample
//!   instant over `Λ + m`): what the accelerometers and an ideal HODO measure;
//! - velocity `encoder`: `v_k = (y_k − y_{k−1})/dt` (the half-sample delay of the backward
//!   difference); `accelerometer_aided`: the observer of [`super::velocity`] on `y_k`, `a_k`;
//! - acceleration `numdiff`: `w_k = LP((v_k − v_{k−1})/dt)` of [`super::robust::NumDiff`];
//!   `hodo`: the output Butterworth of the estimation core (the SOS sections given) on `a_k`:
//!   HODO's own observer lag is left out (it is an ideal acceleration here), the filter's
//!   ≈ 10 samples of group delay are not.
//!
//! The loop is linear; its transition matrix is built column by column by stepping the loop
//! from the unit states, and its poles are the eigenvalues. The verdict takes the largest pole
//! modulus over a grid of `m ∈ [M_min, M_max]` (9 points) and `Λ ∈ [Λ_min, Λ_max]` (5 points).
//!
//! # Margin
//! Required: the loop is stable (`|z| < 1`) with the configured delay and still stable with
//! half a sample more ([`EXTRA_DELAY_SAMPLES`]): the jitter of the cycle closing (the bounded
//! wait of 0.6 ms against the 1 ms period) and of the command's bus time. A full sample is
//! not required: the default sources lose stability between 0.5 and 1 sample of extra delay
//! (measured with this model: |z| = 1.13 at +1 sample for `accelerometer_aided` + `numdiff`).
//!
//! Measured with the default gains (K_0 = 4000, K_1 = −1, 3–15 kg, Λ 0.6–8.5 kg, 0.5 ms):
//! `hodo` (after the 50 Hz Butterworth) |z| = 1.13 for either velocity source, unstable;
//! `numdiff` with the encoder velocity 1.05, unstable (the backward difference's half sample
//! plus the command delay); `numdiff` with `accelerometer_aided` 0.98 (the observer's own 3 Hz
//! pole; the loop's poles are inside it), stable with the margin.

use std::fmt;

use nalgebra::DMatrix;

use super::robust::RobustParams;
use super::{AccelSource, AidedVelocityParams, NumDiffParams, VelocitySource};
use hodo_estimation::filter::SosCoeffs;

/// The stated margin: the loop must stay stable with this much more command delay (samples).
pub const EXTRA_DELAY_SAMPLES: f64 = 0.5;

/// What the loop model needs (per channel; all channels share the gains).
#[derive(Debug, Clone, PartialEq)]
pub struct LoopModelInput {
    /// `[K_0, …, K_p]`.
    pub gains: Vec<f64>,
    /// `[M_min, M_max]` (kg).
    pub mass_bounds_kg: (f64, f64),
    /// Range of the arm's task-space inertia `Λ` (kg).
    pub task_inertia_kg: (f64, f64),
    /// Sample period (s).
    pub dt_s: f64,
    /// Sample → command in effect (s), `> 0`.
    pub command_delay_s: f64,
    /// Velocity source.
    pub velocity: VelocitySource,
    /// Accelerometer-aided observer gains `(l_1, l_2)` (1, 1/s).
    pub aided_gains: (f64, f64),
    /// Acceleration source.
    pub acceleration: AccelSource,
    /// Low-pass factor `β` of the numerical differentiation (1 = none).
    pub numdiff_beta: f64,
    /// The output Butterworth after HODO (`hodo` source).
    pub hodo_filter: SosCoeffs,
}

impl LoopModelInput {
    /// From validated parameters; `hodo_filter` is the estimation core's output filter.
    #[allow(clippy::too_many_arguments)]
    pub fn from_params(
        robust: &RobustParams,
        velocity: VelocitySource,
        aided: &AidedVelocityParams,
        acceleration: AccelSource,
        numdiff: &NumDiffParams,
        hodo_filter: &SosCoeffs,
        task_inertia_kg: (f64, f64),
        command_delay_s: f64,
    ) -> Self {
        let k = robust.gains();
        Self {
            gains: k[..=robust.order()].to_vec(),
            mass_bounds_kg: robust.mass_bounds_kg(),
            task_inertia_kg,
            dt_s: robust.dt_s(),
            command_delay_s,
            velocity,
            aided_gains: aided.gains(),
            acceleration,
            numdiff_beta: numdiff.beta(),
            hodo_filter: *hodo_filter,
        }
    }
}

/// Verdict of the loop model.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopReport {
    /// Largest pole modulus over the grid, configured delay.
    pub pole_max: f64,
    /// Where: `(m, Λ)` (kg).
    pub worst_at_kg: (f64, f64),
    /// Largest pole modulus with [`EXTRA_DELAY_SAMPLES`] more samples of delay.
    pub pole_max_extra_delay: f64,
    /// The configured delay (s).
    pub command_delay_s: f64,
    /// Sources, for the report.
    pub velocity: VelocitySource,
    /// Acceleration source.
    pub acceleration: AccelSource,
}

impl LoopReport {
    /// Stable with the configured delay.
    pub fn stable(&self) -> bool {
        self.pole_max < 1.0
    }
    /// Stable with the configured delay and with [`EXTRA_DELAY_SAMPLES`] more (the stated margin).
    pub fn margin_ok(&self) -> bool {
        self.stable() && self.pole_max_extra_delay < 1.0
    }
}

/// Index layout of the loop state.
struct Layout {
    p: usize,
    fifo: usize,
    n_fifo: usize,
    y_prev: usize,
    aided: usize,
    nd: usize,
    bw: usize,
    n_bw: usize,
    eta: usize,
    order: usize,
    len: usize,
}

impl Layout {
    fn new(order: usize, n_fifo: usize, n_sections: usize) -> Self {
        let p = 0; // v (the position is implicit, see `step`)
        let fifo = 1;
        let y_prev = fifo + n_fifo;
        let aided = y_prev + 1; // q̂, v̂, a_prev
        let nd = aided + 3; // v_prev, lp
        let bw = nd + 2;
        let n_bw = 2 * n_sections;
        let eta = bw + n_bw;
        Self {
            p,
            fifo,
            n_fifo,
            y_prev,
            aided,
            nd,
            bw,
            n_bw,
            eta,
            order,
            len: eta + order,
        }
    }
}

/// One step of the loop from state `x` (see the module docs). `fifo[0]` is the oldest
/// command (in effect at the sample instant), `fifo[n_fifo − 1]` the newest.
///
/// The loop is invariant to a constant shift of the position (it measures velocities and
/// observer residuals only; the p = 1 estimator is a velocity loop), which is a pole at
/// `z = 1` of no consequence for stability. It is removed by keeping the position-like states
/// (`y_{k−1}`, `q̂`) relative to the current position `p_k` and dropping `p` from the state.
fn step(
    inp: &LoopModelInput,
    l: &Layout,
    m_total: f64,
    lambda: f64,
    delta: f64,
    x: &[f64],
) -> Vec<f64> {
    let dt = inp.dt_s;
    let mut nx = vec![0.0; l.len];
    let (pos, vel) = (0.0, x[l.p]);
    let f_a = x[l.fifo];
    let a = f_a / m_total;
    let y = pos;
    // Velocity source.
    let v = match inp.velocity {
        VelocitySource::Encoder => (y - x[l.y_prev]) / dt,
        VelocitySource::AccelerometerAided => {
            let (l1, l2) = inp.aided_gains;
            let (qh, vh, ap) = (x[l.aided], x[l.aided + 1], x[l.aided + 2]);
            let vm = vh + dt * (ap + a) / 2.0;
            let qm = qh + dt * (vh + vm) / 2.0;
            let r = y - qm;
            nx[l.aided] = qm + l1 * r;
            nx[l.aided + 1] = vm + l2 * r;
            nx[l.aided + 2] = a;
            vm + l2 * r
        }
    };
    nx[l.y_prev] = y;
    // Numerical differentiation (always stepped, as the pipeline).
    let d = (v - x[l.nd]) / dt;
    let lp = x[l.nd + 1] + inp.numdiff_beta * (d - x[l.nd + 1]);
    nx[l.nd] = v;
    nx[l.nd + 1] = lp;
    // Butterworth on the sampled acceleration (direct form II transposed per section).
    let mut s = a;
    for (i, sec) in inp
        .hodo_filter
        .sections
        .iter()
        .take(inp.hodo_filter.n_sections)
        .enumerate()
    {
        let (z0, z1) = (x[l.bw + 2 * i], x[l.bw + 2 * i + 1]);
        let out = sec[0] * s + z0;
        nx[l.bw + 2 * i] = sec[1] * s - sec[4] * out + z1;
        nx[l.bw + 2 * i + 1] = sec[2] * s - sec[5] * out;
        s = out;
    }
    let w = match inp.acceleration {
        AccelSource::Numdiff => lp,
        AccelSource::Hodo => s,
    };
    // Estimator chain: update, then output.
    let k = &inp.gains;
    let po = l.order;
    let mut eta = vec![0.0; po];
    for i in 0..po {
        let mut acc = x[l.eta + i];
        let mut fac = 1.0;
        for jj in 1..=(po - i) {
            fac *= dt / jj as f64;
            let higher = if i + jj < po { x[l.eta + i + jj] } else { w };
            acc += fac * higher;
        }
        eta[i] = acc;
    }
    let mut fhat = -k[po] * w;
    for i in 0..po {
        fhat -= k[i] * eta[i];
        nx[l.eta + i] = eta[i];
    }
    let f_new = lambda * w + fhat;
    // Command FIFO: the force after the switch at k dt + δ is fifo[1] (or the new one).
    let f_b = if l.n_fifo >= 2 { x[l.fifo + 1] } else { f_new };
    for i in 0..l.n_fifo.saturating_sub(1) {
        nx[l.fifo + i] = x[l.fifo + i + 1];
    }
    nx[l.fifo + l.n_fifo - 1] = f_new;
    if l.n_fifo == 1 {
        nx[l.fifo] = f_new;
    }
    // Plant: f_a over [0, δ), f_b over [δ, dt).
    let rest = dt - delta;
    let dp =
        dt * vel + (f_a * (delta * dt - delta * delta / 2.0) + f_b * rest * rest / 2.0) / m_total;
    nx[l.p] = vel + (f_a * delta + f_b * rest) / m_total;
    // Relative to the new position p_{k+1} = pos + dp.
    nx[l.y_prev] -= pos + dp;
    if inp.velocity == VelocitySource::AccelerometerAided {
        nx[l.aided] -= pos + dp;
    }
    nx
}

/// The loop's transition matrix for one `(m, Λ)` and delay (s).
pub fn transition(inp: &LoopModelInput, m_kg: f64, lambda_kg: f64, delay_s: f64) -> DMatrix<f64> {
    let dt = inp.dt_s;
    // D = n dt + δ, 0 < δ ≤ dt.
    let n = ((delay_s / dt).ceil() as usize).max(1) - 1;
    let delta = delay_s - n as f64 * dt;
    let order = inp.gains.len().saturating_sub(1).max(1);
    let l = Layout::new(order, n + 1, inp.hodo_filter.n_sections);
    let mut a = DMatrix::zeros(l.len, l.len);
    let mut e = vec![0.0; l.len];
    for c in 0..l.len {
        e.iter_mut().for_each(|x| *x = 0.0);
        e[c] = 1.0;
        let col = step(inp, &l, m_kg + lambda_kg, lambda_kg, delta, &e);
        for r in 0..l.len {
            a[(r, c)] = col[r];
        }
    }
    let _ = l.n_bw;
    a
}

/// Largest pole modulus, without the loop's velocity-reference pole. The p = 1 estimator is a
/// velocity loop whose reference (the velocity at the reset) is a conserved quantity, a pole
/// at exactly `z = 1` that is not an instability: with `numdiff` the loop conserves
/// `η − v_meas + dt (1/β − 1) LP` (the integral of the differentiated velocity is the
/// velocity); with `hodo` it sees accelerations only, so a constant velocity offset is
/// invariant. That one eigenvalue (within 1e-7 of 1) is removed. A matrix with a non-finite
/// entry has no meaningful poles (and the eigenvalue iteration need not end on one): its
/// radius is reported as infinite, i.e. unstable.
fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    let Some(eig) = super::lmi::finite_eigenvalues(a) else {
        return f64::INFINITY;
    };
    let skip = eig
        .iter()
        .position(|z| (*z - nalgebra::Complex::new(1.0, 0.0)).norm() < 1e-7);
    eig.iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != skip)
        .map(|(_, z)| z.norm())
        .fold(0.0, f64::max)
}

/// Largest pole modulus of the loop for one load `m_kg`, arm inertia `lambda_kg` and delay.
pub fn pole_max(inp: &LoopModelInput, m_kg: f64, lambda_kg: f64, delay_s: f64) -> f64 {
    spectral_radius(&transition(inp, m_kg, lambda_kg, delay_s))
}

/// Largest pole modulus over the grid for one delay, and where.
fn worst(inp: &LoopModelInput, delay_s: f64) -> (f64, (f64, f64)) {
    let (m0, m1) = inp.mass_bounds_kg;
    let (l0, l1) = inp.task_inertia_kg;
    let mut best = (0.0, (m0, l0));
    for i in 0..=8 {
        let m = m0 + (m1 - m0) * i as f64 / 8.0;
        for j in 0..=4 {
            let lam = l0 + (l1 - l0) * j as f64 / 4.0;
            let r = pole_max(inp, m, lam, delay_s);
            let r = if r.is_finite() { r } else { f64::INFINITY };
            if r > best.0 {
                best = (r, (m, lam));
            }
        }
    }
    best
}

/// Run the loop model. Degenerate inputs (non-positive period or delay, no gains) give an
/// unstable verdict.
pub fn verify(inp: &LoopModelInput) -> LoopReport {
    let ok = inp.dt_s > 0.0
        && inp.dt_s.is_finite()
        && inp.command_delay_s > 0.0
        && inp.command_delay_s < 1.0
        && inp.gains.len() >= 2
        && inp.gains.iter().all(|k| k.is_finite())
        && inp.mass_bounds_kg.0 > 0.0
        && inp.task_inertia_kg.0 >= 0.0
        && inp.task_inertia_kg.1 >= inp.task_inertia_kg.0;
    if !ok {
        return LoopReport {
            pole_max: f64::INFINITY,
            worst_at_kg: inp.mass_bounds_kg,
            pole_max_extra_delay: f64::INFINITY,
            command_delay_s: inp.command_delay_s,
            velocity: inp.velocity,
            acceleration: inp.acceleration,
        };
    }
    let (r, at) = worst(inp, inp.command_delay_s);
    let (r2, _) = worst(inp, inp.command_delay_s + EXTRA_DELAY_SAMPLES * inp.dt_s);
    LoopReport {
        pole_max: r,
        worst_at_kg: at,
        pole_max_extra_delay: r2,
        command_delay_s: inp.command_delay_s,
        velocity: inp.velocity,
        acceleration: inp.acceleration,
    }
}

impl fmt::Display for LoopReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "  assist loop model (velocity {:?}, acceleration {:?}, tau_lin feedback, command delay {} ms): largest pole |z| = {:.6} at m = {:.2} kg, Lambda = {:.2} kg ({}); with {} more samples of delay |z| = {:.6} ({})",
            self.velocity,
            self.acceleration,
            self.command_delay_s * 1e3,
            self.pole_max,
            self.worst_at_kg.0,
            self.worst_at_kg.1,
            if self.stable() { "stable" } else { "UNSTABLE" },
            EXTRA_DELAY_SAMPLES,
            self.pole_max_extra_delay,
            if self.margin_ok() { "margin ok" } else { "margin NOT met" }
        )
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::AidedVelocity;

    /// The default gains and ranges at 1 kHz, the backward-difference acceleration, a 3 Hz
    /// aided-velocity observer (also returned), with `velocity` and the command delay (s).
    fn input(
        velocity: VelocitySource,
        command_delay_s: f64,
    ) -> (LoopModelInput, AidedVelocityParams) {
        let aided = AidedVelocityParams::from_bandwidth(3.0, 1e-3).expect("valid");
        let inp = LoopModelInput {
            gains: vec![4000.0, -1.0],
            mass_bounds_kg: (3.0, 15.0),
            task_inertia_kg: (0.6, 8.5),
            dt_s: 1e-3,
            command_delay_s,
            velocity,
            aided_gains: aided.gains(),
            acceleration: AccelSource::Numdiff,
            numdiff_beta: 1.0,
            hodo_filter: SosCoeffs::butterworth_lowpass(5, 50.0, 1e3).expect("valid"),
        };
        (inp, aided)
    }

    /// The model's replica of the accelerometer-aided velocity observer is the pipeline's
    /// [`AidedVelocity`] step: from the same estimate `(q̂, v̂, a_prev)`, measured position and
    /// acceleration, the velocity the model feeds on (stored as the differentiator's `v_prev`)
    /// and its `v̂` are the observer's (cargo-mutants: the trapezoid `dt (v̂ + v_m)/2` of the
    /// position prediction as `× 2` passed every verdict test: the poles moved, the verdicts
    /// did not). So is its `q̂`.
    #[test]
    fn the_aided_velocity_replica_is_the_pipelines_observer() {
        let (inp, aided) = input(VelocitySource::AccelerometerAided, 0.5e-3);
        let l = Layout::new(1, 1, inp.hodo_filter.n_sections);
        let (m_total, f_a) = (10.0, 3.0);
        let mut x = vec![0.0; l.len];
        x[l.fifo] = f_a;
        // q̂ relative to the current position (which the model takes as 0), v̂, a_prev.
        let (qh, vh, ap) = (2e-4, 0.05, -0.7);
        x[l.aided] = qh;
        x[l.aided + 1] = vh;
        x[l.aided + 2] = ap;
        let nx = step(&inp, &l, m_total, 2.0, 0.5e-3, &x);
        let mut obs = AidedVelocity::new();
        // Prime with the estimate, then one step at the measured position 0 with the
        // acceleration the model's plant has (f_a/m).
        obs.step(&aided, qh, Some(ap), vh);
        let v = obs.step(&aided, 0.0, Some(f_a / m_total), 0.0);
        assert!((nx[l.nd] - v).abs() < 1e-15, "{} vs {v}", nx[l.nd]);
        assert!(
            (nx[l.aided + 1] - v).abs() < 1e-15,
            "{} vs {v}",
            nx[l.aided + 1]
        );
        assert_eq!(nx[l.aided + 2], f_a / m_total);
        // The model keeps `q̂` relative to the next position, as `y_prev` (the measured 0):
        // `q̂ − y_prev` is the observer's absolute `q̂` (cargo-mutants: `q_m + l_1 r` as
        // `q_m · l_1 r` passed, only the velocities being compared).
        let qh_next = nx[l.aided] - nx[l.y_prev];
        assert!(
            (qh_next - obs.position_rad()).abs() < 1e-18,
            "{qh_next} vs {}",
            obs.position_rad()
        );
    }

    /// One step of the estimator chain of order `gains.len() − 1` from `eta`, with the
    /// `numdiff` source unfiltered: the chain's states after it, `dt` and the acceleration `w`
    /// the chain integrated (the differentiator's output, which the model stores as a state).
    fn chain_step(gains: Vec<f64>, eta: &[f64]) -> (Vec<f64>, f64, f64) {
        let (mut inp, _) = input(VelocitySource::Encoder, 0.5e-3);
        inp.gains = gains;
        let l = Layout::new(eta.len(), 1, inp.hodo_filter.n_sections);
        let mut x = vec![0.0; l.len];
        x[l.p] = 0.3;
        x[l.y_prev] = -2e-4;
        x[l.nd] = 0.1;
        x[l.eta..l.eta + eta.len()].copy_from_slice(eta);
        let nx = step(&inp, &l, 10.0, 2.0, 0.5e-3, &x);
        let w = nx[l.nd + 1];
        assert!(w.abs() > 1.0, "{w}");
        (nx[l.eta..l.eta + eta.len()].to_vec(), inp.dt_s, w)
    }

    /// For p = 2 and p = 3 the estimator chain steps as the pipeline's (zero-order hold on the
    /// acceleration `w`): `η₀' = η₀ + dt η₁ + dt²/2 w`, `η₁' = η₁ + dt w`, and for p = 3, where
    /// a middle state integrates a higher one and `w`, `η₀' = η₀ + dt η₁ + dt²/2 η₂ + dt³/6 w`,
    /// `η₁' = η₁ + dt η₂ + dt²/2 w`, `η₂' = η₂ + dt w` (cargo-mutants: the chain's `dt/j` as
    /// `dt % j`, the same for p = 1, passed; so did the higher state's index `eta + i + jj` as
    /// `eta − i + jj`, the same for `i = 0` and so for p ≤ 2).
    #[test]
    fn the_estimator_chain_for_p2_and_p3_is_the_zoh_integrator() {
        let e = [1e-3, 0.02, -0.7];
        let (got, dt, w) = chain_step(vec![1e4, 200.0, -0.5], &e[..2]);
        let want2 = [e[0] + dt * e[1] + dt * dt / 2.0 * w, e[1] + dt * w];
        let (got3, dt, w3) = chain_step(vec![1e5, 3e3, 30.0, -0.5], &e);
        let want3 = [
            e[0] + dt * e[1] + dt * dt / 2.0 * e[2] + dt * dt * dt / 6.0 * w3,
            e[1] + dt * e[2] + dt * dt / 2.0 * w3,
            e[2] + dt * w3,
        ];
        for (got, want) in [(&got[..], &want2[..]), (&got3[..], &want3[..])] {
            for (i, (g, w)) in got.iter().zip(want).enumerate() {
                assert!((g - w).abs() < 1e-15, "p = {}, η{i}: {g} vs {w}", got.len());
            }
        }
    }

    /// With the `hodo` source the chain integrates the plant's acceleration after the 5th-order
    /// Butterworth; the model's replica of that filter is `sosfilt` (over two steps, so the
    /// sections' state enters; cargo-mutants: `b_0 s + z_0` as `b_0 s − z_0` passed).
    #[test]
    fn the_hodo_filter_replica_is_sosfilt() {
        let (mut inp, _) = input(VelocitySource::Encoder, 0.5e-3);
        inp.acceleration = AccelSource::Hodo;
        let l = Layout::new(1, 1, inp.hodo_filter.n_sections);
        let m_total = 10.0;
        let mut x = vec![0.0; l.len];
        x[l.fifo] = 3.0;
        let x1 = step(&inp, &l, m_total, 2.0, 0.5e-3, &x);
        let x2 = step(&inp, &l, m_total, 2.0, 0.5e-3, &x1);
        // The acceleration each step's filter took: the oldest command over the total mass.
        let a = [x[l.fifo] / m_total, x1[l.fifo] / m_total];
        let y = hodo_estimation::filter::sosfilt(&inp.hodo_filter, &a);
        // p = 1: η' = η + dt w, so w = Δη/dt.
        let dt = inp.dt_s;
        let w = [(x1[l.eta] - x[l.eta]) / dt, (x2[l.eta] - x1[l.eta]) / dt];
        for k in 0..2 {
            assert!(
                (w[k] - y[k]).abs() <= 1e-9 * y[k].abs().max(1e-12),
                "step {k}: {} vs {}",
                w[k],
                y[k]
            );
        }
        assert!(y[1].abs() > 0.0 && a[1] != a[0], "{a:?} {y:?}");
    }

    /// The report says what `check-config` prints: the sources, the largest pole and its
    /// verdict (cargo-mutants: `Display` as an empty string passed).
    #[test]
    fn the_report_prints_the_sources_the_pole_and_the_verdict() {
        let (inp, _) = input(VelocitySource::AccelerometerAided, 0.5e-3);
        let rep = verify(&inp);
        let text = rep.to_string();
        assert!(
            text.contains("assist loop model (velocity AccelerometerAided, acceleration Numdiff")
                && text.contains(&format!("largest pole |z| = {:.6}", rep.pole_max))
                && text.contains(if rep.stable() {
                    "(stable)"
                } else {
                    "(UNSTABLE)"
                }),
            "{text}"
        );
    }

    /// The stated margin needs both poles inside the unit circle: a loop stable with its
    /// configured delay but not with the extra half sample has no margin (cargo-mutants:
    /// `stable() && extra < 1` as `||`, i.e. `stable()` alone, passed).
    #[test]
    fn the_margin_needs_the_extra_delay_stable_too() {
        let (inp, _) = input(VelocitySource::AccelerometerAided, 0.5e-3);
        let mut rep = verify(&inp);
        for (pole, extra, stable, margin) in [
            (0.90, 0.95, true, true),
            (0.90, 1.05, true, false),
            (1.01, 1.05, false, false),
        ] {
            rep.pole_max = pole;
            rep.pole_max_extra_delay = extra;
            assert_eq!(
                (rep.stable(), rep.margin_ok()),
                (stable, margin),
                "{pole} {extra}"
            );
        }
    }

    /// The command FIFO of a delay over two samples (2.5 ms at 1 kHz: three entries) shifts by
    /// one per step and takes the new command at its end (cargo-mutants: the shift reading
    /// `fifo[i − 1]` passed, every test's delay leaving at most two entries).
    #[test]
    fn the_command_fifo_shifts_by_one_sample() {
        let (inp, _) = input(VelocitySource::Encoder, 2.5e-3);
        let l = Layout::new(1, 3, inp.hodo_filter.n_sections);
        let mut x = vec![0.0; l.len];
        x[l.p] = 0.7;
        x[l.fifo..l.fifo + 3].copy_from_slice(&[1.0, 2.0, 3.0]);
        let nx = step(&inp, &l, 10.0, 2.0, 0.5e-3, &x);
        assert_eq!(&nx[l.fifo..l.fifo + 2], &[2.0, 3.0]);
        // The plant (10 kg in all) feels the oldest command, 1 N, for the first δ = 0.5 ms of
        // the period and the next one, 2 N, for the other 0.5 ms: Δv = (1 · 0.5 + 2 · 0.5) ms
        // / 10 kg (cargo-mutants: `fifo[1]` read as `fifo[0]` passed).
        let want = 0.7 + (1.0 * 0.5e-3 + 2.0 * 0.5e-3) / 10.0;
        assert!((nx[l.p] - want).abs() < 1e-15, "{} vs {want}", nx[l.p]);
        // The position moves as two segments of constant acceleration, 1 N then 2 N over
        // 10 kg, each 0.5 ms; the model keeps `y_{k−1}` relative to the new position, so it
        // holds −Δp (cargo-mutants: `δ dt − δ²/2` as `δ dt + δ²/2` passed, the velocity being
        // the only plant state checked).
        let (d, a1, a2) = (0.5e-3, 0.1, 0.2);
        let (p1, v1) = (0.7 * d + a1 * d * d / 2.0, 0.7 + a1 * d);
        let dp = p1 + v1 * d + a2 * d * d / 2.0;
        assert!(
            (nx[l.y_prev] + dp).abs() < 1e-17,
            "{} vs {}",
            nx[l.y_prev],
            -dp
        );
    }
}
