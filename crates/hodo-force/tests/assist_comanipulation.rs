//! Closed-loop comanipulation on the 2-link horizontal arm, S. Lichiardopol, N. van de Wouw, H.
//! Nijmeijer, "Robust disturbance estimation for human–robotic comanipulation" (John Wiley & Sons,
//! 2013), Sec. 5.2 (Fig. 12–14): load m(t) = 40 e^{−t/2} + 10 kg, joint friction a = 5 N·m·s, b = 2
//! N·m (not modelled), encoders 10⁴ pulses/rad, 16-bit gyros, 10 kHz, the emulated human operator
//! of eq. 55 driving the load to (0.5, 0.5) m from (θ1, θ2) = (π/4, 0). The paper's angles are
//! absolute, so in the relative angles of `src/model.rs` the start is q = (π/4, −π/4).
//!
//! Three runs: human alone (τ = 0), human with link compensation (τ = τ_lin, eq. 9), and the
//! estimation/amplification assist (Φ = 3, T = 10 ms, T_0 = 5 ms, Ψ = 7). The test asserts the
//! paper's two claims with the figures measured here: with assistance the set point is reached
//! more accurately and the human force leaves saturation sooner.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

use hodo_force::{
    AssistParams, AssistState, NumDiff, NumDiffParams, RobustInput, RobustParams, RobustState,
};
use hodo_model::{ChainModel, JointVector};
use hodo_testkit::plant::assist_torques;
use hodo_testkit::plant::{mass_exponential, quantise, Friction, Plant};
use vcan_sim::operator::{Operator, OperatorParams};

const DT: f64 = 1e-4;
const SECS: f64 = 8.0;

#[derive(Clone, Copy, PartialEq, Debug)]
enum Mode {
    Human,
    HumanAndLinks,
    Assist,
}

struct Outcome {
    final_error_m: f64,
    last_saturated_s: f64,
    peak_error_late_m: f64,
    mean_abs_force_n: f64,
    assist_active_fraction: f64,
}

fn run(mode: Mode) -> Outcome {
    let rp = RobustParams::paper_2link(DT).expect("valid");
    let ap = AssistParams::paper_2link().expect("valid");
    let nd = NumDiffParams::new(DT, 0.0).expect("valid");
    let op = OperatorParams::paper(DT).expect("valid");
    let mut est = RobustState::new(&rp);
    let mut assist = AssistState::new();
    let mut diff = NumDiff::new();
    let mut human = Operator::new();
    let q0 = JointVector::new(
        std::f64::consts::FRAC_PI_4,
        -std::f64::consts::FRAC_PI_4,
        0.0,
    );
    let mut plant = Plant::new(ChainModel::arm_2link_paper2(), q0);
    plant.friction = Some(Friction::paper());
    let steps = (SECS / DT).round() as usize;
    let mut last_sat = 0.0;
    let mut err_tail = vec![];
    let mut abs_force = 0.0;
    let mut active = 0usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let now_ns = (k as u64) * 100_000;
        let mut q = plant.q;
        let mut dq = plant.dq;
        for i in 0..2 {
            q[i] = quantise(q[i], 1e-4);
            dq[i] = quantise(dq[i], 4.0 / 65536.0);
        }
        let ddq = diff.step(&nd, &dq);
        // The human sees the true load position (visual feedback).
        let fh = human.step(&op, plant.end_effector());
        if fh.saturated[0] || fh.saturated[1] {
            last_sat = t;
        }
        abs_force += (fh.force_n[0].abs() + fh.force_n[1].abs()) * 0.5;
        let tau = match mode {
            Mode::Human => JointVector::zeros(),
            Mode::HumanAndLinks => est.step(&rp, &RobustInput { q, dq, ddq }, false).tau_lin_nm,
            Mode::Assist => {
                assist.handle_enable(now_ns, true);
                let plan = assist.plan(&ap, now_ns, true);
                if plan.restart {
                    est = RobustState::new(&rp);
                }
                let out = est.step(&rp, &RobustInput { q, dq, ddq }, plan.hold_estimate());
                let cmd = assist.command(&ap, &plan, &assist_torques(&out));
                if cmd.active {
                    active += 1;
                }
                JointVector::new(cmd.torque_nm[0], cmd.torque_nm[1], 0.0)
            }
        };
        if t >= SECS - 0.5 {
            let x = plant.end_effector();
            err_tail.push(((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt());
        }
        let f = fh.force_n;
        plant.step(DT, &tau, &move |_| f, &mass_exponential);
    }
    let final_error_m = err_tail.iter().sum::<f64>() / err_tail.len() as f64;
    let peak_error_late_m = err_tail.iter().cloned().fold(0.0, f64::max);
    Outcome {
        final_error_m,
        last_saturated_s: last_sat,
        peak_error_late_m,
        mean_abs_force_n: abs_force / steps as f64,
        assist_active_fraction: active as f64 / steps as f64,
    }
}

#[test]
fn assistance_reaches_the_set_point_more_accurately_and_desaturates_sooner() {
    let h = run(Mode::Human);
    let hl = run(Mode::HumanAndLinks);
    let a = run(Mode::Assist);
    for (name, o) in [
        ("human", &h),
        ("human + links compensation", &hl),
        ("estimation + amplification", &a),
    ] {
        println!(
            "{name:28}: final |x − x_d| = {:.2} mm (max over last 0.5 s {:.2} mm), human force saturated until t = {:.3} s, mean |F_H| = {:.1} N, assist active {:.0} %",
            o.final_error_m * 1e3,
            o.peak_error_late_m * 1e3,
            o.last_saturated_s,
            o.mean_abs_force_n,
            o.assist_active_fraction * 100.0
        );
    }
    assert!(a.assist_active_fraction > 0.999);
    // Without assistance friction leaves a steady-state error (Fig. 13).
    assert!(h.final_error_m > 2e-3 && hl.final_error_m > 2e-3);
    // With assistance the set point is approached much more accurately.
    assert!(
        a.final_error_m < 0.5 * h.final_error_m.min(hl.final_error_m),
        "{} vs {}",
        a.final_error_m,
        h.final_error_m
    );
    // The human force leaves saturation sooner (Fig. 14).
    assert!(
        h.last_saturated_s > 0.0
            && a.last_saturated_s < h.last_saturated_s
            && a.last_saturated_s < hl.last_saturated_s
    );
}
