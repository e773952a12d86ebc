//! The force branch in the core: with `[force.assist] enabled = true`, an `AssistCommand` per
//! cycle; inhibited (Active = 0, status `AssistInhibited`) without the operator's enable, active
//! with it (simulator's operator panel on).

use hodo_core::drive::feed_frame;
use hodo_core::Gateway;
use hodo_gateway::config::GatewayConfig;
use vcan_sim::{Scenario, SimOptions, Simulator};

fn run(operator_enable: bool) -> (Vec<f64>, Vec<f64>, usize) {
    let cfg =
        GatewayConfig::parse("[force.robust]\nacceleration = \"numdiff\"\nvelocity = \"accelerometer_aided\"\n[estimator.accelerometer]\ngravity_compensation = true\n[force.assist]\nenabled = true\nallow_on_gravity_robot = true\nphi = 0.0\n", "assist.toml").expect("parse");
    let v = cfg.validate("assist.toml").expect("valid");
    let params = v.params.clone();
    let mut gw = Gateway::new(&params);
    let sc = Scenario::builtin("case2").expect("case2");
    let opts = SimOptions {
        operator_enable,
        assist: true,
        ..SimOptions::default()
    };
    let mut sim = Simulator::with_options(&sc, 2, opts).expect("sim");
    let cmd = v.gateway_db.message_by_name("AssistCommand").expect("cmd");
    let st = v
        .gateway_db
        .message_by_name("GatewayStatus")
        .expect("status");
    let (mut active, mut inhibited, mut n_cmd) = (Vec::new(), Vec::new(), 0);
    let mut frames = Vec::new();
    let mut outs = Vec::new();
    for _ in 0..400 {
        frames.clear();
        sim.step(&mut frames);
        frames.sort_by_key(|f| f.time);
        for f in &frames {
            feed_frame(&mut gw, f, |o| outs.push(o));
        }
        for o in outs.drain(..) {
            sim.handle_frame(&o);
            if o.frame.id() == cmd.id {
                n_cmd += 1;
                active.push(
                    cmd.decode_signal(&o.frame, cmd.signal("Active").unwrap())
                        .unwrap()
                        .unwrap(),
                );
                let d = o.frame.data();
                assert_eq!(d[15], hodo_can::dbc::crc::crc8_j1850(&d[..15]));
            }
            if o.frame.id() == st.id {
                inhibited.push(
                    st.decode_signal(&o.frame, st.signal("AssistInhibited").unwrap())
                        .unwrap()
                        .unwrap(),
                );
            }
        }
    }
    (active, inhibited, n_cmd)
}

#[test]
fn assist_is_inhibited_without_the_operator_enable() {
    let (active, inhibited, n) = run(false);
    assert!(n >= 399, "one AssistCommand per cycle: {n}");
    assert!(active.iter().all(|&a| a == 0.0));
    assert!(inhibited.iter().skip(1).all(|&b| b == 1.0), "{inhibited:?}");
}

#[test]
fn assist_becomes_active_with_the_operator_enable() {
    let (active, _, n) = run(true);
    assert!(n >= 399, "{n}");
    assert!(active.contains(&1.0), "assist never became active");
}
