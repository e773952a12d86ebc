//! The logs of `run` on stderr: plain text (no ANSI colour codes) when stderr is not a
//! terminal, as when it goes to a file or journald; and an interface given on the command
//! line that is not an interface name is blamed on its option, not on the config.

use crate::support;

use std::path::Path;
use support::{hodo_gateway, TempDir};

#[test]
fn logs_into_a_file_or_pipe_carry_no_colour_codes() {
    let dir = TempDir::new("run-logs");
    // CPU affinity to CPU 0 needs no privilege and is logged before the interfaces are opened.
    let default =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/default.toml"))
            .unwrap();
    let cfg = default.replace("# cpu_affinity = [1]", "cpu_affinity = [0]");
    assert_ne!(cfg, default);
    let cfg = dir.write("affinity.toml", cfg);
    for no_color in [None, Some("1")] {
        let mut cmd = hodo_gateway();
        cmd.args(["run", "--iface-sensors", "nosuchcan0", "--config"])
            .arg(&cfg)
            .env_remove("NO_COLOR");
        if let Some(v) = no_color {
            cmd.env("NO_COLOR", v);
        }
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("real-time: cpu affinity [0]"), "{err}");
        assert!(!err.contains('\u{1b}'), "no ANSI escape codes: {err:?}");
    }
}

#[test]
fn a_bad_interface_option_is_a_usage_error_blamed_on_the_option() {
    for opt in ["--iface-sensors", "--iface-gateway"] {
        for name in ["", "bad name", "a/b", "sixteen_bytes_ab"] {
            let out = hodo_gateway().args(["run", opt, name]).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{opt} {name:?}: {err}");
            assert!(
                err.contains(&format!("{opt}: `{name}` is not an interface name")),
                "{err}"
            );
            assert!(!err.contains("<embedded default config>"), "{err}");
        }
    }
}
