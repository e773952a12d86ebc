//! The gateway config from arbitrary TOML: `GatewayConfig::parse`, then the root crate's
//! validation into the immutable parameters (`GatewayConfig::check`, then
//! `CheckedConfig::verify`), then a `Gateway` built from them.
//!
//! Only configs whose `[dbc]` entries are `builtin:…` are validated: a path would make the
//! fuzzer read whatever file it names (a device such as `/dev/zero` never ends).
//!
//! Properties, besides "no panic": a config that parses is written back by serde/toml and
//! parses to the same config; `validate` is exactly `check` then `verify`.
#![no_main]

use hodo_core::Gateway;
use hodo_gateway::config::GatewayConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let Ok(text) = std::str::from_utf8(input) else {
        return;
    };
    let Ok(cfg) = GatewayConfig::parse(text, "fuzz.toml") else {
        return;
    };
    if let Ok(back) = toml::to_string(&cfg) {
        let again = GatewayConfig::parse(&back, "back.toml");
        // NaN is not equal to itself: compare the texts then.
        match again {
            Ok(again) if again == cfg => {}
            Ok(again) => assert_eq!(
                toml::to_string(&again).ok(),
                Some(back),
                "config changed through toml"
            ),
            Err(e) => panic!("written config does not parse: {e}\n{back}"),
        }
    }
    if !(cfg.dbc.sensors.starts_with("builtin:") && cfg.dbc.gateway.starts_with("builtin:")) {
        return;
    }
    let strict = cfg.validate("fuzz.toml");
    let checked = cfg.check("fuzz.toml");
    match (&strict, checked) {
        (Ok(v), Ok(c)) => {
            let _ = c.advice();
            let again = c
                .verify()
                .unwrap_or_else(|e| panic!("validate ok, verify not: {e}"));
            assert_eq!(again.origin, v.origin);
            let gw = Gateway::new(&v.params);
            assert_eq!(gw.stats().frames.total(), 0);
        }
        (Ok(_), Err(e)) => panic!("validate ok, check not: {e}"),
        (Err(_), Ok(c)) => assert!(c.verify().is_err(), "validate refused what verify accepts"),
        (Err(_), Err(_)) => {}
    }
});
