//! `report`'s input layer on arbitrary bytes: a candump log (`hodo_can::candump::LogReader`)
//! through the report's collector (`hodo_report::Collector`, the embedded default config's
//! joints, sample period and `cycle.max_silence_ms`), then the analysis (`hodo_report::analyze`).
//!
//! Properties, besides "no panic" and no runaway allocation: the recording has at most one row
//! per sensor frame (memory follows the samples present, not the time span, whatever the
//! timestamps: gaps, stray future times, time going backward); its sample indices increase
//! strictly; every row's session exists; the analysis either fails with a typed error or
//! reports every joint.
#![no_main]

use hodo_can::candump::LogReader;
use hodo_can::dbc::Database;
use hodo_gateway::config::load_validated;
use hodo_report::{analyze, Collector, JointNames, Params};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

/// What does not depend on the input: the embedded default config's databases, joint names
/// and report parameters (its validation alone costs more than a small input's run).
struct Setup {
    dbs: Vec<Database>,
    names: Vec<JointNames>,
    force: String,
    sample_period_ns: u64,
    max_silence_ns: u64,
    params: Params,
}

fn setup() -> Option<&'static Setup> {
    static S: OnceLock<Option<Setup>> = OnceLock::new();
    S.get_or_init(|| {
        let v = load_validated(None).ok()?;
        let r = &v.roles;
        let names = v.report_joint_names();
        let links = v
            .params
            .estimator()
            .joint
            .iter()
            .map(|j| j.link_encoder)
            .collect();
        let mut params = Params::new(1.0 / v.params.estimator().dt_s, 2, 20.0, links);
        params.margin_s = 0.01;
        Some(Setup {
            dbs: vec![v.sensors_db.clone(), v.gateway_db.clone()],
            names,
            force: r.interaction_force.clone(),
            sample_period_ns: v.params.core().sample_period_ns,
            max_silence_ns: v.params.core().max_silence_ns,
            params,
        })
    })
    .as_ref()
}

fuzz_target!(|input: &[u8]| {
    let Some(s) = setup() else {
        return;
    };
    let Ok(mut col) = Collector::new(
        &s.dbs,
        &s.names,
        &s.force,
        s.sample_period_ns,
        s.max_silence_ns,
    ) else {
        return;
    };
    let mut reader = LogReader::new(input, true);
    let mut frames = 0u64;
    while let Ok(Some(f)) = reader.next_frame() {
        col.push(f.time, &f.frame);
        frames += 1;
        if frames > 200_000 {
            break;
        }
    }
    let rec = col.finish();
    assert!(
        rec.len() as u64 <= rec.sensor_frames,
        "more rows than sensor frames"
    );
    assert!(
        rec.sample.windows(2).all(|w| w[0] < w[1]),
        "rows out of order"
    );
    assert!(rec
        .session
        .iter()
        .all(|&s| (s as usize) < rec.sessions.len()));
    if let Ok((rep, _)) = analyze(&rec, &s.params) {
        assert_eq!(rep.joints.len(), s.names.len());
    }
});
