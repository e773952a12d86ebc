//! The emulated human operator of S. Lichiardopol, N. van de Wouw, H. Nijmeijer, "Robust
//! disturbance estimation for human–robotic comanipulation" (John Wiley & Sons, 2013), Sec. 5.2
//! (eq. 55), reusable by the simulator.
//!
//! # Continuous model (per Cartesian direction)
//! A PD position controller with a first-order low-pass, on the task-space error
//! `e = x_d − x` (m), saturated:
//!
//! `F_H = sat_{±F_max}( H(s) e )`,  `H(s) = K_d (T_d s + 1)/(T_PL s + 1) = 250 (1 + s)/(s/(2π) + 1)`
//!
//! (`K_d` = 250 N/m, `T_d` = 1 s, `T_PL` = 1/(2π) s, `F_max` = 250 N, set point (0.5, 0.5) m).
//! The force acts on the load at the end effector, base frame, positive along the axes.
//!
//! # Discretisation
//! Bilinear (Tustin) transform at the sample period `dt`, `s = (2/dt)(z − 1)/(z + 1)`:
//! `y_k = (K_d (a₁ e_k + a₀ e_{k−1}) − d₀ y_{k−1}) / d₁`, `a₁ = 2T_d/dt + 1`, `a₀ = 1 − 2T_d/dt`,
//! `d₁ = 2T_PL/dt + 1`, `d₀ = 1 − 2T_PL/dt`; `F_H,k = sat(y_k)`. The linear filter state is not
//! affected by the saturation (no anti-windup, as a plain saturated transfer function). The
//! operator starts at rest (`e_{−1} = y_{−1} = 0`), so the first sample sees the error appear as
//! a step (initial force `≈ K_d T_d/T_PL · e₀`, saturated).

/// An operator parameter out of range: its dotted path and what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {what}")]
pub struct OperatorParamError {
    /// Dotted scenario path, e.g. `sim.operator.kd_n_per_m`.
    pub path: &'static str,
    /// What is wrong.
    pub what: String,
}

/// Immutable operator parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorParams {
    /// Set point `x_d` (m).
    pub setpoint_m: [f64; 2],
    /// Saturation `F_max` (N).
    pub saturation_n: f64,
    kd: f64,
    a1: f64,
    a0: f64,
    d1: f64,
    d0: f64,
}

impl OperatorParams {
    /// `kd_n_per_m = K_d`, `td_s = T_d`, `tpl_s = T_PL`, at sample period `dt_s`.
    pub fn new(
        setpoint_m: [f64; 2],
        kd_n_per_m: f64,
        td_s: f64,
        tpl_s: f64,
        saturation_n: f64,
        dt_s: f64,
    ) -> Result<Self, OperatorParamError> {
        let checks = [
            (
                "sim.operator.kd_n_per_m",
                kd_n_per_m,
                kd_n_per_m.is_finite() && kd_n_per_m >= 0.0,
            ),
            ("sim.operator.td_s", td_s, td_s.is_finite() && td_s >= 0.0),
            (
                "sim.operator.tpl_s",
                tpl_s,
                tpl_s.is_finite() && tpl_s >= 0.0,
            ),
            (
                "sim.operator.saturation_n",
                saturation_n,
                saturation_n.is_finite() && saturation_n >= 0.0,
            ),
            ("sim.operator.dt_s", dt_s, dt_s.is_finite() && dt_s > 0.0),
            (
                "sim.operator.setpoint_m",
                setpoint_m[0] + setpoint_m[1],
                setpoint_m.iter().all(|x| x.is_finite()),
            ),
        ];
        for (path, v, ok) in checks {
            if !ok {
                return Err(OperatorParamError {
                    path,
                    what: format!("out of range or not finite: {v}"),
                });
            }
        }
        Ok(Self {
            setpoint_m,
            saturation_n,
            kd: kd_n_per_m,
            a1: 2.0 * td_s / dt_s + 1.0,
            a0: 1.0 - 2.0 * td_s / dt_s,
            d1: 2.0 * tpl_s / dt_s + 1.0,
            d0: 1.0 - 2.0 * tpl_s / dt_s,
        })
    }

    /// The paper's operator (eq. 55) at sample period `dt_s`.
    pub fn paper(dt_s: f64) -> Result<Self, OperatorParamError> {
        Self::new(
            [0.5, 0.5],
            250.0,
            1.0,
            1.0 / (2.0 * std::f64::consts::PI),
            250.0,
            dt_s,
        )
    }
}

/// Operator state (per direction: last error and last unsaturated output).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Operator {
    e_prev: [f64; 2],
    y_prev: [f64; 2],
}

/// Output of one operator step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OperatorOutput {
    /// Applied force `F_H` (N).
    pub force_n: [f64; 2],
    /// Per direction: the saturation is active.
    pub saturated: [bool; 2],
}

impl Operator {
    /// Operator at rest.
    pub fn new() -> Self {
        Self::default()
    }
    /// One sample with the load position `x` (m). Non-finite positions (or an overflowing filter) hold the last output.
    pub fn step(&mut self, p: &OperatorParams, position_m: [f64; 2]) -> OperatorOutput {
        let mut out = OperatorOutput::default();
        for i in 0..2 {
            let e = p.setpoint_m[i] - position_m[i];
            let y_new = (p.kd * (p.a1 * e + p.a0 * self.e_prev[i]) - p.d0 * self.y_prev[i]) / p.d1;
            let ok = e.is_finite() && y_new.is_finite();
            let y = if ok { y_new } else { self.y_prev[i] };
            if ok {
                self.e_prev[i] = e;
                self.y_prev[i] = y;
            }
            let f = y.clamp(-p.saturation_n, p.saturation_n);
            out.force_n[i] = f;
            out.saturated[i] = y.abs() > p.saturation_n;
        }
        out
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn dc_gain_and_initial_jump() {
        let p = OperatorParams::new(
            [0.0, 0.0],
            250.0,
            1.0,
            1.0 / (2.0 * std::f64::consts::PI),
            1e9,
            1e-4,
        )
        .expect("valid");
        let mut o = Operator::new();
        let first = o.step(&p, [-0.01, 0.0]);
        // Tustin initial value ≈ K_d T_d / T_PL · e (exact: K_d a1/d1 · e).
        let expect =
            250.0 * (2.0 / 1e-4 + 1.0) / (2.0 / (2.0 * std::f64::consts::PI) / 1e-4 + 1.0) * 0.01;
        assert!(
            (first.force_n[0] - expect).abs() < 1e-9,
            "{}",
            first.force_n[0]
        );
        let mut last = first;
        for _ in 0..50_000 {
            last = o.step(&p, [-0.01, 0.0]);
        }
        assert!((last.force_n[0] - 2.5).abs() < 1e-6, "{}", last.force_n[0]); // DC gain K_d
        let ps = OperatorParams::paper(1e-4).expect("valid");
        let mut os = Operator::new();
        let s = os.step(&ps, [0.85, 0.85]);
        assert!(s.saturated[0] && s.force_n[0] == -250.0);
    }
}
