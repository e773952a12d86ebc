//! The gateway's TOML config: interfaces and DBC files, the role map (which message and signal
//! plays which role), cycle assembly and watchdog timing, real-time options and the estimator's
//! own parameters (`[estimator]`, an [`EstimatorConfig`]).
//!
//! [`GatewayConfig`] is the serde form (every table `deny_unknown_fields`; every key optional with
//! the defaults of the embedded [`DEFAULT_CONFIG_TOML`], the simulated rehabilitation robot).
//! [`GatewayConfig::parse`] reports syntax and type errors with the file, the 1-based line and
//! column (from toml's byte span) and what was expected; [`GatewayConfig::validate`] turns it into
//! the immutable [`ValidatedConfig`] (interface names checked, DBC files loaded, estimator
//! parameters validated) from which [`hodo_core::CoreParams`] resolves the role map.

use hodo_can::dbc::{Database, DbcError, BUILTIN_DBC};
use hodo_can::frame::IfaceName;
use hodo_core::roles::{CycleConfig, RolesConfig};
use hodo_core::{CoreParamError, CoreParams, GatewayParamError, GatewayParams};
use hodo_estimation::estimator::{EstimatorConfig, EstimatorParams, ParamError};
use hodo_force::{ForceConfig, ForceParamError, ForceParams};

pub use crate::runtime::rt::RealtimeConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The embedded default config (the simulated 3-link rehabilitation robot on `vcan0`).
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../config/default.toml");

/// Origin string used in errors for the embedded default.
pub const DEFAULT_CONFIG_ORIGIN: &str = "<embedded default config>";

/// Errors loading or validating a config. Every variant names its origin (file).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Could not read the file.
    #[error("{origin}: cannot read config: {source}")]
    Io {
        /// File path.
        origin: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax error, wrong type, unknown or missing key.
    #[error("{origin}:{line}:{column}: {message}")]
    Parse {
        /// File path.
        origin: String,
        /// 1-based line (0 when toml gave no position).
        line: usize,
        /// 1-based column in characters (0 when toml gave no position).
        column: usize,
        /// What toml said (what was found and what was expected).
        message: String,
    },
    /// A value parses but is out of its valid range.
    #[error("{origin}: {key}: {what}")]
    Invalid {
        /// File path.
        origin: String,
        /// Dotted key, e.g. `cycle.bounded_wait_us`.
        key: String,
        /// What is wrong and what was expected.
        what: String,
    },
    /// A DBC file named by the config failed to load.
    #[error("{origin}: dbc: {source}")]
    Dbc {
        /// Config file path.
        origin: String,
        /// The DBC error (names the DBC file).
        #[source]
        source: DbcError,
    },
    /// The `[force]` table failed validation.
    #[error("{origin}: {source}")]
    Force {
        /// Config file path.
        origin: String,
        /// The force module's error (dotted path and what was expected).
        #[source]
        source: ForceParamError,
    },
    /// The parts do not fit together, or a gain fails its check.
    #[error("{origin}: {source}")]
    Check {
        /// Config file path.
        origin: String,
        /// What does not fit or which gain check fails.
        #[source]
        source: GatewayParamError,
    },
    /// The `[estimator]` table failed validation.
    #[error("{origin}: estimator.{source}")]
    Estimator {
        /// Config file path.
        origin: String,
        /// The estimator's own error (dotted path and what was expected).
        #[source]
        source: ParamError,
    },
}

/// The whole config file.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GatewayConfig {
    /// Bus name → network interface.
    #[serde(default)]
    pub interfaces: InterfacesConfig,
    /// Bus name → DBC file.
    #[serde(default)]
    pub dbc: DbcConfig,
    /// Cycle assembly, status and watchdog timing.
    #[serde(default)]
    pub cycle: CycleConfig,
    /// Real-time options of `run`.
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// Role map: which message and signal plays which role.
    #[serde(default)]
    pub roles: RolesConfig,
    /// Robot model, calibrations, gains and filters; `None` = the built-in robot.
    #[serde(default)]
    pub estimator: Option<EstimatorConfig>,
    /// Robust interaction-force estimator, NDOB baseline and assist mode (`[force]`).
    #[serde(default)]
    pub force: ForceConfig,
}

/// `[interfaces]`: bus name → network interface.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct InterfacesConfig {
    /// Sensor bus (sensors.dbc), e.g. `can0`.
    pub sensors: String,
    /// Gateway bus (gateway.dbc): estimates out, operator enable in, e.g. `can1`.
    pub gateway: String,
}

impl Default for InterfacesConfig {
    fn default() -> Self {
        Self {
            sensors: "vcan0".into(),
            gateway: "vcan0".into(),
        }
    }
}

/// `[dbc]`: bus name → DBC file (`builtin:dbc/<file>.dbc` or a path).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DbcConfig {
    /// DBC of the sensor bus.
    pub sensors: String,
    /// DBC of the gateway bus.
    pub gateway: String,
}

impl Default for DbcConfig {
    fn default() -> Self {
        Self {
            sensors: "builtin:dbc/sensors.dbc".into(),
            gateway: "builtin:dbc/gateway.dbc".into(),
        }
    }
}

/// 1-based (line, column) of byte offset `pos` in `text` (column counted in characters).
pub fn line_column(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = text.get(..pos).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before.get(line_start..).map_or(0, |s| s.chars().count()) + 1;
    (line, column)
}

impl GatewayConfig {
    /// Parse TOML text; `origin` names it in errors (file:line:column: message).
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str::<Self>(text).map_err(|e| {
            let (line, column) = e.span().map_or((0, 0), |s| line_column(text, s.start));
            ConfigError::Parse {
                origin: origin.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })
    }

    /// The embedded default config.
    pub fn embedded_default() -> Result<Self, ConfigError> {
        Self::parse(DEFAULT_CONFIG_TOML, DEFAULT_CONFIG_ORIGIN)
    }

    /// Read and parse a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            origin: origin.clone(),
            source,
        })?;
        Self::parse(&text, &origin)
    }

    /// Check every part and that the parts fit together, with every gain verified: interface
    /// names, the DBC files (loaded), the cycle timing and the role map ([`CoreParams::new`]), the
    /// real-time options, the estimator and force parameters, and [`GatewayParams::new`].
    /// `origin` is the config's path (DBC paths are relative to its directory) or
    /// [`DEFAULT_CONFIG_ORIGIN`]. Every command that computes with a config goes through this.
    pub fn validate(&self, origin: &str) -> Result<ValidatedConfig, ConfigError> {
        self.check(origin)?.verify()
    }

    /// As [`Self::validate`] up to the gain checks, which are left to the caller: HODO gains
    /// that fail the Hurwitz check and robust-force gains that fail Theorem 2 are kept, for
    /// `check-config` to print. The result holds no [`GatewayParams`], so it cannot run a
    /// gateway; [`CheckedConfig::verify`] makes the one that can.
    pub fn check(&self, origin: &str) -> Result<CheckedConfig, ConfigError> {
        let invalid = |key: &str, what: String| ConfigError::Invalid {
            origin: origin.to_string(),
            key: key.to_string(),
            what,
        };
        let iface = |key: &str, name: &str| {
            IfaceName::new(name).ok_or_else(|| {
                invalid(
                    key,
                    format!(
                        "`{name}` is not an interface name (1..=15 bytes, no whitespace or `/`)"
                    ),
                )
            })
        };
        let sensors_iface = iface("interfaces.sensors", &self.interfaces.sensors)?;
        let gateway_iface = iface("interfaces.gateway", &self.interfaces.gateway)?;
        self.realtime
            .check()
            .map_err(|(key, what)| invalid(&format!("realtime.{key}"), what))?;
        self.cycle.check().map_err(|e| core_error(origin, e))?;
        let base = Path::new(origin)
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let sensors_db = load_dbc(&self.dbc.sensors, &base, origin)?;
        let gateway_db = load_dbc(&self.dbc.gateway, &base, origin)?;
        let core = CoreParams::new(
            &self.roles,
            &self.cycle,
            &sensors_db,
            &gateway_db,
            gateway_iface,
        )
        .map_err(|e| core_error(origin, e))?;
        let estimator = match &self.estimator {
            Some(e) => EstimatorParams::from_config_with_report(e).map_err(|source| {
                ConfigError::Estimator {
                    origin: origin.to_string(),
                    source,
                }
            })?,
            None => EstimatorParams::rehab_default(),
        };
        if estimator.joints != core.joints {
            return Err(invalid(
                "roles.joints",
                format!(
                    "{} joints in the role map but the estimator has {}",
                    core.joints, estimator.joints
                ),
            ));
        }
        let force = ForceParams::for_estimator(&self.force, &estimator).map_err(|source| {
            ConfigError::Force {
                origin: origin.to_string(),
                source,
            }
        })?;
        Ok(CheckedConfig {
            origin: origin.to_string(),
            sensors_iface,
            gateway_iface,
            sensors_db,
            gateway_db,
            roles: self.roles.clone(),
            cycle: self.cycle.clone(),
            realtime: self.realtime.clone(),
            builtin_estimator: self.estimator.is_none(),
            core,
            estimator,
            force,
        })
    }
}

fn core_error(origin: &str, e: CoreParamError) -> ConfigError {
    let (key, what) = match e {
        CoreParamError::Cycle { key, what } => (format!("cycle.{key}"), what),
        CoreParamError::Roles(e) => ("roles".to_string(), e.to_string()),
    };
    ConfigError::Invalid {
        origin: origin.to_string(),
        key,
        what,
    }
}

/// The builtin DBC `BUILTIN_DBC[i]` (`name`, `text`), parsed once per process: its text is a constant, so every
/// later config check gets a clone of the same [`Database`] instead of parsing it again (two
/// builtin DBC files are about 32 kB of text, and `check-config`, `validate` and the fuzz
/// target check a config more than once). A text that fails to parse (not one of the
/// project's, whose parse is tested) is parsed again for its error.
fn builtin_dbc(i: usize, name: &str, text: &str) -> Result<Database, DbcError> {
    static PARSED: OnceLock<Vec<Option<Database>>> = OnceLock::new();
    let parsed = PARSED.get_or_init(|| {
        BUILTIN_DBC
            .iter()
            .map(|(n, t)| Database::parse(t, n).ok())
            .collect()
    });
    match parsed.get(i).and_then(Option::as_ref) {
        Some(db) => Ok(db.clone()),
        None => Database::parse(text, name),
    }
}

/// Load `builtin:<name>` or a path (relative to `base`).
fn load_dbc(spec: &str, base: &Path, origin: &str) -> Result<Database, ConfigError> {
    let res = if let Some(name) = spec.strip_prefix("builtin:") {
        match BUILTIN_DBC
            .iter()
            .enumerate()
            .find(|(_, (n, _))| *n == name)
        {
            Some((i, (n, text))) => builtin_dbc(i, n, text),
            None => {
                let known: Vec<String> = BUILTIN_DBC
                    .iter()
                    .map(|(n, _)| format!("builtin:{n}"))
                    .collect();
                return Err(ConfigError::Invalid {
                    origin: origin.to_string(),
                    key: "dbc".into(),
                    what: format!("unknown builtin DBC `{spec}`; known: {}", known.join(", ")),
                });
            }
        }
    } else {
        let p = PathBuf::from(spec);
        Database::load(&if p.is_absolute() { p } else { base.join(p) })
    };
    res.map_err(|source| ConfigError::Dbc {
        origin: origin.to_string(),
        source,
    })
}

/// The parts of a config that each passed their own checks, before the gain checks
/// ([`GatewayConfig::check`]): what `check-config` prints.
#[derive(Debug, Clone)]
pub struct CheckedConfig {
    /// Where it came from.
    pub origin: String,
    /// Sensor bus interface.
    pub sensors_iface: IfaceName,
    /// Gateway bus interface.
    pub gateway_iface: IfaceName,
    /// Sensor bus DBC.
    pub sensors_db: Database,
    /// Gateway bus DBC.
    pub gateway_db: Database,
    /// The role map (resolved against the DBC files into [`Self::core`]).
    pub roles: RolesConfig,
    /// The cycle timing (checked by [`CycleConfig::check`]).
    pub cycle: CycleConfig,
    /// The real-time options of `run` (checked by [`RealtimeConfig::check`]).
    pub realtime: RealtimeConfig,
    /// The config has no `[estimator]`: the built-in (simulated) robot's model runs.
    pub builtin_estimator: bool,
    /// Timing and role map.
    pub core: CoreParams,
    /// Estimator parameters; HODO gains not yet verified.
    pub estimator: EstimatorParams,
    /// Force parameters; robust gains not yet verified.
    pub force: ForceParams,
}

impl CheckedConfig {
    /// Verify the gains and that the parts fit together ([`GatewayParams::new`]).
    pub fn verify(self) -> Result<ValidatedConfig, ConfigError> {
        let origin = self.origin;
        let params = GatewayParams::new(self.core, self.estimator, self.force).map_err(|e| {
            ConfigError::Check {
                origin: origin.clone(),
                source: e,
            }
        })?;
        Ok(ValidatedConfig {
            origin,
            sensors_iface: self.sensors_iface,
            gateway_iface: self.gateway_iface,
            sensors_db: self.sensors_db,
            gateway_db: self.gateway_db,
            roles: self.roles,
            cycle: self.cycle,
            realtime: self.realtime,
            builtin_estimator: self.builtin_estimator,
            params,
        })
    }

    /// The advice that is not a failed check, the same for every command: a bus whose
    /// worst-case load is over [`BUS_LOAD_LIMIT_PERCENT`], and `realtime.cpu_affinity` CPUs this
    /// process may not run on here (`run` would then fail to apply it).
    pub fn advice(&self) -> Vec<String> {
        advice(
            [("sensors", &self.sensors_db), ("gateway", &self.gateway_db)],
            &self.realtime,
        )
    }
}

/// Worst-case bus load (percent of the bit rate) above which a bus is reported as overloaded.
pub const BUS_LOAD_LIMIT_PERCENT: f64 = 80.0;

fn advice(dbs: [(&str, &Database); 2], realtime: &RealtimeConfig) -> Vec<String> {
    let mut out = Vec::new();
    for (bus, db) in dbs {
        let load = hodo_can::busload::bus_load(db);
        if load.load_percent > BUS_LOAD_LIMIT_PERCENT {
            out.push(format!(
                "{bus} bus ({}): worst-case load {:.2} % exceeds {BUS_LOAD_LIMIT_PERCENT} % (hodo-gateway busload shows the messages)",
                load.name, load.load_percent
            ));
        }
    }
    if let Some(cpus) = &realtime.cpu_affinity {
        let bad = crate::runtime::rt::unavailable_cpus(cpus);
        if !bad.is_empty() {
            out.push(format!("realtime.cpu_affinity: CPU {bad:?} not available to this process on this machine (see `nproc`, /sys/devices/system/cpu/online); `run` would fail to apply it"));
        }
    }
    out
}

/// A config that passed every check: interfaces, loaded DBC files, the role map, the real-time
/// options, and the verified parameters of the gateway.
#[derive(Debug, Clone)]
pub struct ValidatedConfig {
    /// Where it came from.
    pub origin: String,
    /// Sensor bus interface.
    pub sensors_iface: IfaceName,
    /// Gateway bus interface.
    pub gateway_iface: IfaceName,
    /// Sensor bus DBC.
    pub sensors_db: Database,
    /// Gateway bus DBC.
    pub gateway_db: Database,
    /// The role map (resolved into [`GatewayParams::core`]).
    pub roles: RolesConfig,
    /// The cycle timing.
    pub cycle: CycleConfig,
    /// The real-time options of `run`.
    pub realtime: RealtimeConfig,
    /// The config has no `[estimator]`: the built-in (simulated) robot's model runs.
    pub builtin_estimator: bool,
    /// The immutable, verified parameters of the gateway: role map and timing, estimator, force.
    pub params: GatewayParams,
}

impl ValidatedConfig {
    /// As [`CheckedConfig::advice`].
    pub fn advice(&self) -> Vec<String> {
        advice(
            [("sensors", &self.sensors_db), ("gateway", &self.gateway_db)],
            &self.realtime,
        )
    }

    /// Print [`Self::advice`] on stderr, one `warning:` line each: what every command that
    /// computes with a config says before it starts.
    pub fn warn(&self) {
        for a in self.advice() {
            eprintln!("warning: {}: {a}", self.origin);
        }
    }

    /// The role map's names of each joint's messages and signals, as the report reads a
    /// recording (its truth messages are `Truth_Joint<N>` of the builtin truth DBC).
    pub fn report_joint_names(&self) -> Vec<hodo_report::JointNames> {
        let r = &self.roles;
        r.joints
            .iter()
            .enumerate()
            .map(|(i, j)| hodo_report::JointNames {
                sensors: vec![
                    j.motor_encoder.clone(),
                    j.link_encoder.clone(),
                    j.accelerometer.clone(),
                ],
                link_encoder: j.link_encoder.clone(),
                count_signal: r.encoder_signals.count.clone(),
                error_signal: r.encoder_signals.error.clone(),
                counter_signal: r.encoder_signals.counter.clone(),
                estimates: j.estimates.clone(),
                truth: format!("Truth_Joint{}", i + 1),
            })
            .collect()
    }
}

/// Load `path` (or the embedded default when `None`) and validate it.
pub fn load_validated(path: Option<&Path>) -> Result<ValidatedConfig, ConfigError> {
    match path {
        Some(p) => GatewayConfig::load(p)?.validate(&p.display().to_string()),
        None => GatewayConfig::embedded_default()?.validate(DEFAULT_CONFIG_ORIGIN),
    }
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;
    use hodo_force::VelocitySource;

    #[test]
    fn aided_velocity_with_gravity_needs_the_gravity_compensation() {
        let check = |gc: bool| {
            let mut c = GatewayConfig::default();
            c.force.robust.velocity = VelocitySource::AccelerometerAided;
            let mut e = EstimatorConfig::rehab_default();
            e.accelerometer.gravity_compensation = gc;
            c.estimator = Some(e);
            c.validate("aided.toml")
                .map(|_| ())
                .map_err(|e| e.to_string())
        };
        let e = check(false).expect_err("the rehabilitation robot has gravity in its plane");
        assert!(
            e.contains("force.robust.velocity") && e.contains("gravity_compensation"),
            "{e}"
        );
        assert_eq!(check(true), Ok(()));
    }

    #[test]
    fn embedded_default_equals_serde_defaults() {
        let parsed = GatewayConfig::embedded_default();
        assert!(parsed.is_ok(), "{parsed:?}");
        assert_eq!(parsed.ok(), Some(GatewayConfig::default()));
        // An empty file is the default too.
        assert_eq!(
            GatewayConfig::parse("", "x").ok(),
            Some(GatewayConfig::default())
        );
    }

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("a\nbc\nd", 0), (1, 1));
        assert_eq!(line_column("a\nbc\nd", 3), (2, 2));
        assert_eq!(line_column("a\nbc\nd", 5), (3, 1));
    }

    #[test]
    fn unknown_key_names_line_and_column() {
        let text = "[cycle]\nsample_period_us = 1000\n  bounded_wiat_us = 600\n";
        match GatewayConfig::parse(text, "bad.toml") {
            Err(ConfigError::Parse {
                origin,
                line,
                column,
                message,
            }) => {
                assert_eq!(origin, "bad.toml");
                assert_eq!((line, column), (3, 3), "{message}");
                assert!(message.contains("bounded_wiat_us"), "{message}");
                assert!(
                    message.contains("bounded_wait_us"),
                    "expected keys listed: {message}"
                );
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn wrong_type_names_line_and_column() {
        let text = "[interfaces]\nsensors = 5\n";
        match GatewayConfig::parse(text, "t.toml") {
            Err(
                e @ ConfigError::Parse {
                    line: 2,
                    column: 11,
                    ..
                },
            ) => {
                let s = e.to_string();
                assert!(s.starts_with("t.toml:2:11: "), "{s}");
                assert!(s.contains("string"), "{s}");
            }
            other => panic!("expected a parse error at 2:11, got {other:?}"),
        }
    }
}
