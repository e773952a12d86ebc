//! The estimator configuration that measured test bounds depend on, every value set here rather
//! than taken from the defaults (which other work tunes): the rehabilitation robot's calibration
//! (`EstimatorConfig::rehab_default`'s robot and joints) with the observer gains, filters and
//! options below.

use hodo_estimation::estimator::EstimatorConfig;

/// GM observer gain `K_m` (1/s) of [`pinned_estimator`].
pub const GM_KM: f64 = 50.0;

/// HODO gains `[K1..K6]` of [`pinned_estimator`]: `s³ + K₂s² + K₄s + K₆` with `K₆ = 0.45 K₂K₄`.
pub const HODO_GAINS: [f64; 6] = [1.0, 450.0, 5.0, 1.75e4, 50.0, 0.45 * 450.0 * 1.75e4];

/// The rehabilitation robot with the gains the tests were measured with, and the accelerometers'
/// gravity compensation as given.
pub fn pinned_estimator(gravity_compensation: bool) -> EstimatorConfig {
    let mut cfg = EstimatorConfig::rehab_default();
    cfg.fs_hz = 1000.0;
    cfg.accelerometer.gravity_compensation = gravity_compensation;
    cfg.accelerometer.discharge_time_constant_s = 0.5;
    cfg.output_filter.order = 5;
    cfg.output_filter.cutoff_hz = 50.0;
    cfg.gm_force.min_singular_value_m = 0.02;
    let o = &mut cfg.observer;
    o.model_friction = true;
    o.coulomb_smoothing_rad_s = 0.01;
    o.external_torque_compensation = true;
    let v = |x: f64| vec![x; 3];
    o.gm.km_per_s = Some(v(GM_KM));
    (o.gm.order, o.gm.cutoff_hz) = (None, None);
    let [k1, k2, k3, k4, k5, k6] = HODO_GAINS;
    o.hodo.k1 = v(k1);
    o.hodo.k2 = v(k2);
    o.hodo.k3 = v(k3);
    o.hodo.k4 = v(k4);
    o.hodo.k5 = v(k5);
    o.hodo.k6 = v(k6);
    o.hodo.l1_rad_s = v(10.0);
    (o.sosml.k1, o.sosml.k2, o.sosml.k3, o.sosml.k4) = (v(1.0), v(450.0), v(5.0), v(2.0e4));
    (o.smo.t1, o.smo.t2, o.smo.s1, o.smo.s2) = (v(2.0), v(450.0), v(10.0), v(1.0e5));
    cfg
}
