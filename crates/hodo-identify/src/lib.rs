//! The numerics of `hodo-gateway identify`: from the sensor samples of a commissioning run
//! (one [`CycleInput`] per 1 kHz sample, as the gateway's core assembles them) and a base
//! `EstimatorConfig`, the robot's encoder zeros, spring stiffness, link base parameters,
//! friction and accelerometer calibration, each with its standard error. No I/O.
//!
//! # Signals ([`signals`])
//! Angles are decoded with the base calibration (`q̃`, `θ̃`; `EncoderUnwrap`), the measured
//! deflection is `d̃ = θ̃/N − q̃`. In every run of samples where all encoders are valid,
//! `q̃`, `d̃` and the accelerometer volts pass a zero-phase Butterworth low-pass
//! (`sosfiltfilt`, order 4, `cutoff_hz`), and `q̇`, `q̈` are the central first and second
//! differences of `q̃` through the same zero-phase filter — `report`'s reference acceleration.
//! The first and last `max(padlen, 0.2 s)` samples of every run are not used.
//!
//! # Model of the measurement
//! With the base calibration, `q̃ = q + δ_l` (link encoder zero error) and the true joint
//! torque is `τ = k d̃ − c_j`, where `c_j = k (δ_m/N − δ_l) + τ₀` lumps the motor–link zero
//! difference and the torque offset (they cannot be told apart; the torque offset is kept
//! from the base and the motor zero takes the rest). The rigid-body model (crate `chain`):
//! `τ = Y(q, q̇, q̈) π + τ_p`, with `τ_p` the known payload's torque where attached.
//!
//! # Stage A: static poses (robots with gravity in their plane)
//! Runs with `|q̇| < 0.02 rad/s` and `|q̈| < 0.2 rad/s²` on every joint for at least 0.5 s are
//! static poses (the settled half averaged; the friction at the mean creep velocity, from a
//! first pass of the whole method, is subtracted in the second). At rest `τ_j = Σ_{i≥j} G_i φ(θ_i)`,
//! `φ(θ) = g_x sin θ − g_y cos θ`, `G_i = m_i c_i + l_i Σ_{k>i} m_k` (the chain's first moments);
//! with `θ_i = θ̃_i − Δ_i`, `Δ_i = Σ_{k≤i} δ_l,k`:
//! `G_i φ(θ̃_i − Δ_i) = A_i φ(θ̃_i) + B_i φ'(θ̃_i)`, `A_i = G_i cos Δ_i`, `B_i = −G_i sin Δ_i`,
//! linear in `(c_j, A_i, B_i)` (and `k_j` with the payload). `Δ_i = atan(−B_i/A_i)`
//! (|Δ| < π/2) starts a Gauss–Newton fit of `(c_j, G_i, Δ_i, k_j)` to the same equations with
//! the payload's torque at the corrected angles (the payload rotates with `Δ` too; a fixed-point
//! iteration diverges when the payload's moment exceeds the link's own). The centre of mass is
//! on the link's axis, as the model has it. On a robot with gravity, stage B then refines the
//! link zeros over the whole motion: with `q = q̃ − δ_l − ε`,
//! `Y(q)π ≈ Y(q̃ − δ_l)π − Σ_i ∂(Yπ + τ_p)/∂q_i ε_i` (π of the previous pass, the base's in the
//! first), so `ε` enters the least squares linearly; its σ is the link zero's. Needs `2n + 1` poses and a
//! well-conditioned fit; without gravity (a horizontal arm) the link zeros are not observable
//! and are kept.
//!
//! # Stage B: dynamics
//! Every `decimate`-th sample (after the zero-phase filter; none within `3/cutoff_hz` of the
//! payload's attachment or removal, which the filter smears) gives one row per joint of
//! `Y(q̃ − δ_l, q̇, q̈) π + c_j − k_j d̃_j = −τ_p,j` (`k` known, i.e. moved to the right, without
//! a payload segment: the scale of torque versus inertia is not identifiable from the robot's
//! own motion). Only a base set of columns is estimated: in the order `I + m c²`, `m c`, `b`,
//! `f_c`, `m` per link, a column is kept when it raises the rank of the regressor on generic
//! random states (SVD, relative tolerance 1e-9), so the masses that the fixed-base chain
//! regroups into the previous link's first moment and inertia (Gautier & Khalil, "Direct
//! calculation of minimum set of inertial parameters of serial robots", IEEE Trans. Robotics
//! and Automation 6(3), 1990) stay at the base config's values; the rest is identified with the
//! dynamics unchanged. The weighted least squares (weights `1/σ_j` from a first unweighted
//! pass's residuals per joint) is solved by the SVD of the column-equilibrated matrix
//! (nalgebra), whose condition number `κ = σ_max/σ_min` must stay below `max_condition`
//! (else the parameter with the largest share of the weakest singular vector is named as
//! not excited). Covariance `s² D V Σ⁻² Vᵀ D`, `s²` the weighted residual variance, inflated
//! by the residuals' integrated autocorrelation time (the rows are not independent after
//! the low-pass). Every fifth 2 s block is held out and predicted: the cross-validation.
//! Viscous and Coulomb friction need each joint to move both ways faster than 0.05 rad/s
//! for at least 2 % of the samples.
//!
//! # Stage C: accelerometers
//! The X (tangential) and Y (radial) axes of link `i`'s sensor see, through the discharge
//! high-pass `H(s) = τ_d s/(τ_d s + 1)` (discretized as the gateway does) and the sensitivity
//! `s = S·10⁻³·G/g₀` (V per m/s²):
//! `V_x = s_x H[a_i·u⊥_i] + (s_x r_i) H[α_i]`, `V_y = s_y H[a_i·u_i − r_i ω_i²]`, `a_i` the
//! proper acceleration of joint `i`'s origin from the identified kinematics. For a given `τ_d`
//! both are linear; `τ_d`, common to all sensors, minimises the total X residual (golden
//! section on `ln τ_d` in [0.05, 20] s); its standard error comes from the curvature of that
//! profile. The Z axis (normal to the plane) sees no acceleration: its sensitivity is kept.
//! Only `S·G` is observable; the conditioner gain is kept.
#![forbid(unsafe_code)]

pub mod chain;
mod fit;
pub mod signals;

pub use fit::{identify, Identified, Options, Param, Payload, Source};

use hodo_estimation::sensors::CycleInput;

/// Why a log set cannot be identified (each names what is missing and what to do).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// The logs do not excite a parameter.
    #[error("not identifiable: {0}")]
    NotExcited(String),
    /// The base config does not fit the logs.
    #[error("base config: {0}")]
    Base(String),
    /// The identified parameters are not a valid model.
    #[error("the identified model is not physical: {0}")]
    NotPhysical(String),
}

/// One log's samples, one [`CycleInput`] per sample period (gaps as empty inputs).
pub type LogSamples = Vec<CycleInput>;
