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
use hodo_core::{CoreParams, GatewayParams};
use hodo_estimation::estimator::{EstimatorConfig, EstimatorParams, ParamError};
use hodo_force::{AssistLaw, ForceConfig, ForceParamError, ForceParams, VelocitySource};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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

/// `[realtime]`: options of `run`. Each one that is set must succeed, or `run` exits 5.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority 1..=99.
    pub sched_fifo_priority: Option<i32>,
    /// CPUs to pin the gateway thread to.
    pub cpu_affinity: Option<Vec<usize>>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub mlockall: bool,
    /// `SO_RCVBUF` of the receive sockets (bytes).
    pub rcvbuf_bytes: usize,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            sched_fifo_priority: None,
            cpu_affinity: None,
            mlockall: false,
            rcvbuf_bytes: 1 << 20,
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

    /// The config of vcan-sim's `load3-comanip` (`demo --scenario load3-comanip` and
    /// `tests/assist_load3.rs`): `config/load3.toml`'s estimation core with the scenario's joint
    /// friction (5 N·m·s, 2 N·m per joint, as an identification would give it: the admittance
    /// assist's observer and friction compensation need it) and `config/load3-comanip.toml`'s
    /// `[force]` (the admittance assist).
    pub fn load3_comanip() -> Result<Self, ConfigError> {
        let mut c = Self::parse(
            include_str!("../config/load3-comanip.toml"),
            "config/load3-comanip.toml",
        )?;
        let load3 = Self::parse(include_str!("../config/load3.toml"), "config/load3.toml")?;
        c.estimator = load3.estimator;
        if let Some(e) = c.estimator.as_mut() {
            for l in &mut e.robot.links {
                l.viscous_nms = 5.0;
                l.coulomb_nm = 2.0;
            }
        }
        Ok(c)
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

    /// Check ranges and interface names, load the DBC files, resolve the role map and validate
    /// the estimator and force parameters: every check a later step could fail on. `origin` is
    /// the config's path (DBC paths are relative to its directory) or [`DEFAULT_CONFIG_ORIGIN`].
    pub fn validate(&self, origin: &str) -> Result<ValidatedConfig, ConfigError> {
        self.validate_with(origin, true)
    }

    /// As [`Self::validate`], but HODO gains that fail the Hurwitz check are kept (the failure is
    /// in `params.estimator.hurwitz`): for `check-config`, which reports it as a failed check.
    /// Never run a gateway on the result without checking [`ValidatedConfig::gains_failed`].
    pub fn validate_for_report(&self, origin: &str) -> Result<ValidatedConfig, ConfigError> {
        self.validate_with(origin, false)
    }

    fn validate_with(
        &self,
        origin: &str,
        reject_failed_gains: bool,
    ) -> Result<ValidatedConfig, ConfigError> {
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
        let c = &self.cycle;
        if !(100..=100_000).contains(&c.sample_period_us) {
            return Err(invalid(
                "cycle.sample_period_us",
                format!("{} is outside 100..=100000 µs", c.sample_period_us),
            ));
        }
        if c.bounded_wait_us == 0 || c.bounded_wait_us >= 2 * c.sample_period_us {
            return Err(invalid(
                "cycle.bounded_wait_us",
                format!(
                    "{} µs: expected 1 ..< 2 × sample_period_us = {} µs",
                    c.bounded_wait_us,
                    2 * c.sample_period_us
                ),
            ));
        }
        if c.status_period_ms == 0 || c.status_period_ms > 10_000 {
            return Err(invalid(
                "cycle.status_period_ms",
                format!("{} is outside 1..=10000 ms", c.status_period_ms),
            ));
        }
        if c.stale_timeout_ms == 0 || c.stale_timeout_ms * 1000 < c.sample_period_us {
            return Err(invalid(
                "cycle.stale_timeout_ms",
                format!(
                    "{} ms: expected at least one sample period",
                    c.stale_timeout_ms
                ),
            ));
        }
        let min_silence_ms = c
            .status_period_ms
            .max((2 * c.sample_period_us).div_ceil(1000));
        let max_silence_ms = c.status_period_ms * hodo_core::drive::MAX_STATUS_PER_INPUT as u64;
        if !(min_silence_ms..=max_silence_ms).contains(&c.max_silence_ms) {
            return Err(invalid(
                "cycle.max_silence_ms",
                format!(
                    "{} ms: expected {min_silence_ms}..={max_silence_ms} ms (at least a status period and two sample periods, at most {} status periods)",
                    c.max_silence_ms,
                    hodo_core::drive::MAX_STATUS_PER_INPUT
                ),
            ));
        }
        let r = &self.realtime;
        if let Some(p) = r.sched_fifo_priority {
            if !(1..=99).contains(&p) {
                return Err(invalid(
                    "realtime.sched_fifo_priority",
                    format!("{p} is outside 1..=99"),
                ));
            }
        }
        if let Some(cpus) = &r.cpu_affinity {
            if cpus.is_empty() || cpus.iter().any(|&c| c >= 1024) {
                return Err(invalid(
                    "realtime.cpu_affinity",
                    "expected a non-empty list of CPU numbers < 1024".into(),
                ));
            }
        }
        if !(4096..=(256 << 20)).contains(&r.rcvbuf_bytes) {
            return Err(invalid(
                "realtime.rcvbuf_bytes",
                format!("{} is outside 4096..=268435456", r.rcvbuf_bytes),
            ));
        }
        let n = self.roles.joints.len();
        if !(1..=hodo_model::MAX_JOINTS).contains(&n) {
            return Err(invalid(
                "roles.joints",
                format!("{n} joints: expected 1..={}", hodo_model::MAX_JOINTS),
            ));
        }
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
        .map_err(|e| invalid("roles", e.to_string()))?;
        let estimator = estimator_params(self, origin, reject_failed_gains)?;
        let force = force_params(self, origin, &estimator)?;
        Ok(ValidatedConfig {
            origin: origin.to_string(),
            config: self.clone(),
            sensors_iface,
            gateway_iface,
            sensors_db,
            gateway_db,
            params: GatewayParams {
                core,
                estimator,
                force,
            },
        })
    }
}

/// Load `builtin:<name>` or a path (relative to `base`).
fn load_dbc(spec: &str, base: &Path, origin: &str) -> Result<Database, ConfigError> {
    let res = if let Some(name) = spec.strip_prefix("builtin:") {
        match BUILTIN_DBC.iter().find(|(n, _)| *n == name) {
            Some((n, text)) => Database::parse(text, n),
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

/// A config that passed every check: interfaces, loaded DBC files, the role map, estimator and
/// force parameters.
#[derive(Debug, Clone)]
pub struct ValidatedConfig {
    /// Where it came from.
    pub origin: String,
    /// The serde form.
    pub config: GatewayConfig,
    /// Sensor bus interface.
    pub sensors_iface: IfaceName,
    /// Gateway bus interface.
    pub gateway_iface: IfaceName,
    /// Sensor bus DBC.
    pub sensors_db: Database,
    /// Gateway bus DBC.
    pub gateway_db: Database,
    /// The immutable parameters of the gateway: role map and timing, estimator, force.
    pub params: GatewayParams,
}

impl ValidatedConfig {
    /// Whether some joint's HODO gains fail the Hurwitz check (only possible after
    /// [`GatewayConfig::validate_for_report`]).
    pub fn gains_failed(&self) -> bool {
        let e = &self.params.estimator;
        e.hurwitz.iter().take(e.joints).any(|h| !h.hurwitz)
    }

    /// The estimator's sample rate `estimator.fs_hz` against the cycle's
    /// `1e6 / cycle.sample_period_us`: `Some(what)` when they differ by more than 1e-6 relative
    /// (the estimator would integrate with the wrong `dt`).
    pub fn sample_rate_mismatch(&self) -> Option<String> {
        let fs_cycle = 1e6 / self.config.cycle.sample_period_us as f64;
        let fs_est = 1.0 / self.params.estimator.dt_s;
        ((fs_est - fs_cycle).abs() > 1e-6 * fs_cycle).then(|| {
            format!(
                "estimator.fs_hz = {fs_est} Hz does not match cycle.sample_period_us = {} µs ({fs_cycle} Hz)",
                self.config.cycle.sample_period_us
            )
        })
    }

    /// The CPUs of `realtime.cpu_affinity` this process may not run on: those outside its
    /// allowed set (`sched_getaffinity`: online and permitted by the cgroup/cpuset), which is
    /// what `run`'s `sched_setaffinity` needs. Empty when no affinity is configured or when the
    /// allowed set cannot be read.
    pub fn unavailable_cpus(&self) -> Vec<usize> {
        let Some(cpus) = &self.config.realtime.cpu_affinity else {
            return Vec::new();
        };
        // SAFETY: a zeroed cpu_set_t is a valid empty set, filled by the kernel; CPU_ISSET only
        // reads inside it (larger numbers are filtered out before it).
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
                return Vec::new();
            }
            cpus.iter()
                .copied()
                .filter(|&c| c >= libc::CPU_SETSIZE as usize || !libc::CPU_ISSET(c, &set))
                .collect()
        }
    }
}

/// Validate `[estimator]` (or take the built-in robot when it is absent) and check that it has
/// as many joints as the role map.
fn estimator_params(
    cfg: &GatewayConfig,
    origin: &str,
    reject_failed_gains: bool,
) -> Result<EstimatorParams, ConfigError> {
    let from = if reject_failed_gains {
        EstimatorParams::from_config
    } else {
        EstimatorParams::from_config_with_report
    };
    let estimator = match &cfg.estimator {
        Some(e) => from(e).map_err(|source| ConfigError::Estimator {
            origin: origin.to_string(),
            source,
        })?,
        None => EstimatorParams::rehab_default(),
    };
    let n = cfg.roles.joints.len();
    if estimator.joints != n {
        return Err(ConfigError::Invalid {
            origin: origin.to_string(),
            key: "roles.joints".into(),
            what: format!(
                "{n} joints in the role map but the estimator has {}",
                estimator.joints
            ),
        });
    }
    Ok(estimator)
}

/// Validate `[force]` for the estimator's robot model and sample period.
///
/// On a robot with gravity in its plane paper 002's assist (`force.assist.law = "multiplexed"`)
/// is refused unless
/// `force.assist.allow_on_gravity_robot = true` (simulation experiments), and then only with
/// `force.assist.phi = 0` (and, checked by [`ForceParams::from_config`], a load-weight calibration and
/// `load_gravity = "in_estimate"`): the passive operator's load is held (with
/// `force.assist.deadband_n` and `damping_n_s_per_m`) but the assisted operator does not beat the
/// human alone on vcan-sim's `load3-comanip`; see the README's assist section. The admittance
/// law ([`hodo_force::admittance`]) is accepted there, and the assist loop model
/// (paper 002's estimation loop) is not run for it.
///
/// `force.robust.velocity = "accelerometer_aided"` on a robot with gravity in its plane
/// needs `estimator.accelerometer.gravity_compensation = true`: the 356A01 is AC-coupled,
/// so without the compensation the changing gravity projection reaches the fused velocity
/// as an acceleration bias of several rad/s² (measured on `load3`) and the loop diverges.
fn force_params(
    cfg: &GatewayConfig,
    origin: &str,
    estimator: &EstimatorParams,
) -> Result<ForceParams, ConfigError> {
    let err = |source| ConfigError::Force {
        origin: origin.to_string(),
        source,
    };
    let r = &cfg.force.robust;
    let g = estimator.model.gravity();
    if r.enabled
        && r.velocity == VelocitySource::AccelerometerAided
        && (g[0] != 0.0 || g[1] != 0.0)
        && !estimator.gravity_compensation
    {
        return Err(err(ForceParamError::new(
                "force.robust.velocity",
                "accelerometer_aided needs estimator.accelerometer.gravity_compensation = true on a robot with gravity in its plane (the 356A01 is AC-coupled: the changing gravity projection would bias the velocity)",
            )));
    }
    let multiplexed = cfg.force.assist.law == AssistLaw::Multiplexed;
    if cfg.force.assist.enabled
        && multiplexed
        && (g[0] != 0.0 || g[1] != 0.0)
        && !cfg.force.assist.allow_on_gravity_robot
    {
        return Err(err(ForceParamError::new(
            "force.assist.enabled",
            "paper 002's assist (force.assist.law = \"multiplexed\") is refused on a robot with gravity in its plane: on vcan-sim's load3-comanip the assisted operator does not beat the human alone (final error 36.8 mm vs 7.1 mm with force.assist.deadband_n = 4 and damping_n_s_per_m = 400, which hold a passive operator's leg within 1 mm over 2 s, for twelve noise seeds; without them it drifts by 30 mm, limit 5 mm) (tests/assist_load3.rs; README, section on the assist); use force.assist.law = \"admittance\" there (config/load3-comanip.toml), or set force.assist.allow_on_gravity_robot = true for simulation experiments",
        )));
    }
    if cfg.force.assist.enabled
        && multiplexed
        && (g[0] != 0.0 || g[1] != 0.0)
        && cfg.force.assist.phi > 0.0
    {
        return Err(err(ForceParamError::new(
            "force.assist.phi",
            format!("must be 0 on a robot with gravity in its plane, got {}: the amplified estimate is the human's force less the joint friction, and on vcan-sim's load3-comanip the assisted operator does not beat the human alone (final error 36.8 mm vs 7.1 mm, out of saturation after 50 ms vs 42 ms, with force.assist.deadband_n = 4 and damping_n_s_per_m = 400; without them a passive operator's leg drifts by 30 mm (phi = 0) to 220 mm (phi = 1) over 2 s) (tests/assist_load3.rs)", cfg.force.assist.phi),
        )));
    }
    let fp = ForceParams::from_config(&cfg.force, &estimator.model, estimator.dt_s).map_err(err)?;
    if fp.assist.enabled() && fp.admittance.is_none() {
        let rep = assist_loop_report(&cfg.force, &fp, estimator);
        if !rep.margin_ok() {
            return Err(err(ForceParamError::new(
                "force.robust",
                format!("the assist loop model finds the loop {} (largest pole |z| = {:.4} at m = {:.2} kg, task-space inertia {:.2} kg; with {} more samples of command delay |z| = {:.4}, required < 1): with the acceleration and velocity sources as configured ({:?}, {:?}) the estimation loop does not hold the load; acceleration = \"numdiff\" with numdiff_tau_s = 0 and velocity = \"accelerometer_aided\" pass for the default gains (hodo-gateway check-config prints the model)",
                    if rep.stable() { "stable without the required margin" } else { "unstable" },
                    rep.pole_max, rep.worst_at_kg.0, rep.worst_at_kg.1,
                    hodo_force::loop_model::EXTRA_DELAY_SAMPLES,
                    rep.pole_max_extra_delay, fp.acceleration, fp.velocity),
            )));
        }
    }
    Ok(fp)
}

/// The assist loop model ([`hodo_force::loop_model`]) of validated force
/// parameters, with the estimation core's output filter (the `hodo` source).
pub fn assist_loop_report(
    cfg: &ForceConfig,
    fp: &ForceParams,
    estimator: &EstimatorParams,
) -> hodo_force::loop_model::LoopReport {
    use hodo_force::loop_model::{verify, LoopModelInput};
    let a = &cfg.assist;
    verify(&LoopModelInput::from_params(
        &fp.robust,
        fp.velocity,
        &fp.aided_velocity,
        fp.acceleration,
        &fp.numdiff,
        &estimator.output_filter,
        (a.task_inertia_kg[0], a.task_inertia_kg[1]),
        a.command_delay_s,
    ))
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
