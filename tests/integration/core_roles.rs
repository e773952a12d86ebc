//! The role map names every signal the core reads or writes: a gateway DBC whose signals are
//! renamed works once the `[roles.*_signals]` tables name them, and produces the same bytes;
//! without them, validation names the missing signal.

use crate::support::default_validated;
use hodo_can::dbc::BUILTIN_DBC;
use hodo_can::frame::{TimedFrame, Timestamp};
use hodo_core::drive::{feed_frame, flush_cycles};
use hodo_core::{CycleEstimator, Gateway};
use hodo_gateway::config::{GatewayConfig, ValidatedConfig};
use hodo_testkit::gateway as testkit;
use testkit::{SensorFrames, TagEstimator};

const MS: u64 = 1_000_000;

/// The builtin gateway DBC with some signals renamed (same layout), written to a temp file.
fn renamed_gateway_dbc(tag: &str) -> String {
    let text = BUILTIN_DBC
        .iter()
        .find(|(n, _)| *n == "dbc/gateway.dbc")
        .map(|(_, t)| *t)
        .expect("builtin gateway.dbc");
    let renames = [
        ("HodoAccelRaw", "HodoRaw"),
        ("Fx", "ForceX"),
        ("FramesLate", "LateFrames"),
        ("Joint2Torque", "Torque2"),
        ("Enable", "DeadMan"),
    ];
    // Whole identifiers only (`Enable`, not `AssistEnable`), in every section that names them.
    let mut renamed = String::with_capacity(text.len());
    let mut word = String::new();
    for c in text.chars().chain(std::iter::once('\n')) {
        if c.is_ascii_alphanumeric() || c == '_' {
            word.push(c);
            continue;
        }
        renamed.push_str(
            renames
                .iter()
                .find(|(from, _)| *from == word)
                .map_or(word.as_str(), |(_, to)| to),
        );
        word.clear();
        renamed.push(c);
    }
    renamed.pop();
    for (from, to) in renames {
        assert!(
            !renamed.contains(&format!(" SG_ {from} ")) && renamed.contains(&format!(" SG_ {to} ")),
            "{from}"
        );
    }
    let p = std::env::temp_dir().join(format!("hodo-core-roles-{}-{tag}.dbc", std::process::id()));
    std::fs::write(&p, renamed).expect("write dbc");
    p.display().to_string()
}

fn validate(toml: &str) -> Result<ValidatedConfig, String> {
    GatewayConfig::parse(toml, "roles.toml")
        .and_then(|c| c.validate("roles.toml"))
        .map_err(|e| e.to_string())
}

const RENAMES: &str = "[roles.estimates_signals]\nhodo_raw = \"HodoRaw\"\n\
    [roles.interaction_force_signals]\nfx = \"ForceX\"\n\
    [roles.status_signals]\nframes_late = \"LateFrames\"\n\
    [roles.assist_command_signals]\njoint_torque = [\"Joint1Torque\", \"Torque2\", \"Joint3Torque\"]\n\
    [roles.assist_enable_signals]\nenable = \"DeadMan\"\n";

/// 50 samples of every sensor, one enable frame per sample; the output frames and the stats.
fn run(v: &ValidatedConfig, sensors: &SensorFrames) -> (Vec<TimedFrame>, hodo_core::GatewayStats) {
    run_with(
        Gateway::with_estimator(v.params.core(), TagEstimator::default()),
        v,
        sensors,
    )
}

fn run_with<E: CycleEstimator>(
    mut gw: Gateway<E>,
    v: &ValidatedConfig,
    sensors: &SensorFrames,
) -> (Vec<TimedFrame>, hodo_core::GatewayStats) {
    let en = v
        .gateway_db
        .message_by_name("AssistEnable")
        .expect("AssistEnable");
    let mut out = Vec::new();
    for k in 0..50u64 {
        let t0 = 1_000 * MS + k * MS;
        for f in sensors.sample(k, Timestamp(t0), 20_000) {
            feed_frame(&mut gw, &f, |o| out.push(o));
        }
        let mut e = en.encoder();
        for (name, v) in [("DeadMan", 1), ("Enable", 1), ("Counter", (k % 256) as i64)] {
            if let Some(s) = en.signal(name) {
                e.set_raw(s, v).expect("encodes");
            }
        }
        feed_frame(
            &mut gw,
            &TimedFrame {
                time: Timestamp(t0 + 500_000),
                iface: v.gateway_iface,
                frame: e.frame(),
            },
            |o| out.push(o),
        );
    }
    flush_cycles(&mut gw, |o| out.push(o));
    (out, *gw.stats())
}

#[test]
fn renamed_signals_named_in_the_role_map_give_the_same_bytes() {
    let v0 = default_validated();
    let sensors = crate::support::sensor_frames(&v0);
    let dbc = renamed_gateway_dbc("same");
    let v1 = validate(&format!("[dbc]\ngateway = \"{dbc}\"\n{RENAMES}"))
        .expect("renamed config validates");
    let (a, sa) = run(&v0, &sensors);
    let (b, sb) = run(&v1, &sensors);
    assert!(a.len() > 100, "{}", a.len());
    assert_eq!(a, b);
    assert_eq!(sa, sb);
    assert_eq!(sa.frames.wrong_length, 0);
    assert_eq!(sa.frames.used, 50 * (sensors.len() as u64 + 1));
    // The real pipeline with the assist: the command frames too.
    let assist = "[force.robust]\nacceleration = \"numdiff\"\nvelocity = \"accelerometer_aided\"\n[estimator.accelerometer]\ngravity_compensation = true\n[force.assist]\nenabled = true\nallow_on_gravity_robot = true\nphi = 0.0\n";
    let v0 = validate(assist).expect("assist config validates");
    let v1 = validate(&format!("[dbc]\ngateway = \"{dbc}\"\n{RENAMES}{assist}"))
        .expect("renamed config validates");
    let (a, _) = run_with(Gateway::new(&v0.params), &v0, &sensors);
    let (b, _) = run_with(Gateway::new(&v1.params), &v1, &sensors);
    let cmd = v0
        .gateway_db
        .message_by_name("AssistCommand")
        .expect("AssistCommand")
        .id;
    assert_eq!(a.iter().filter(|o| o.frame.id() == cmd).count(), 50);
    assert_eq!(a, b);
    let _ = std::fs::remove_file(dbc);
}

#[test]
fn a_renamed_signal_the_role_map_does_not_know_is_an_error_naming_it() {
    let dbc = renamed_gateway_dbc("missing");
    let e = validate(&format!("[dbc]\ngateway = \"{dbc}\"\n")).expect_err("must fail");
    assert!(
        e.contains("roles.joints[0].estimates") && e.contains("`HodoAccelRaw`"),
        "{e}"
    );
    let only_estimates =
        format!("[dbc]\ngateway = \"{dbc}\"\n[roles.estimates_signals]\nhodo_raw = \"HodoRaw\"\n");
    let e = validate(&only_estimates).expect_err("must fail");
    assert!(
        e.contains("roles.interaction_force") && e.contains("`Fx`"),
        "{e}"
    );
    let _ = std::fs::remove_file(dbc);
}

/// The builtin DBC `file` (e.g. `dbc/gateway.dbc`) with `old` (which it holds once) replaced
/// by `replacement`, written to a temp file.
fn edited_builtin_dbc(file: &str, tag: &str, old: &str, replacement: &str) -> String {
    let text = BUILTIN_DBC
        .iter()
        .find(|(n, _)| *n == file)
        .map(|(_, t)| *t)
        .expect("builtin DBC");
    assert_eq!(text.matches(old).count(), 1, "{old}");
    let stem = file.trim_start_matches("dbc/").trim_end_matches(".dbc");
    let p = std::env::temp_dir().join(format!(
        "hodo-core-roles-{stem}-{}-{tag}.dbc",
        std::process::id()
    ));
    std::fs::write(&p, text.replace(old, replacement)).expect("write dbc");
    p.display().to_string()
}

fn edited_gateway_dbc(tag: &str, old: &str, replacement: &str) -> String {
    edited_builtin_dbc("dbc/gateway.dbc", tag, old, replacement)
}

fn edited_sensors_dbc(tag: &str, old: &str, replacement: &str) -> String {
    edited_builtin_dbc("dbc/sensors.dbc", tag, old, replacement)
}

/// An output message's rolling counter must hold 0–255 and its CRC must be the last byte
/// (the CRC-8 is computed over the bytes before it): a 4-bit counter or a CRC moved into a
/// reserved bit range are refused at validation, naming the signal, instead of failing to
/// encode in every cycle or protecting the wrong bytes.
#[test]
fn output_counter_and_crc_must_fit_the_rolling_counter_and_the_last_byte() {
    let cases = [
        (
            " SG_ Counter : 112|8@1+ (1,0) [0|255] \"\" JointNode1",
            " SG_ Counter : 112|4@1+ (1,0) [0|15] \"\" JointNode1",
            "`AssistCommand.Counter` must be an unsigned",
        ),
        (
            " SG_ Crc : 120|8@1+ (1,0) [0|255] \"\" JointNode1",
            " SG_ Crc : 104|8@1+ (1,0) [0|255] \"\" JointNode1",
            "`AssistCommand.Crc` must be an unsigned, unmultiplexed 8-bit signal filling the last byte",
        ),
        (
            " SG_ Crc : 120|8@1+ (1,0) [0|255] \"\" JointNode1",
            " SG_ Crc : 120|8@1- (1,0) [-128|127] \"\" JointNode1",
            "`AssistCommand.Crc` must be an unsigned",
        ),
    ];
    for (i, (old, new, needle)) in cases.into_iter().enumerate() {
        let dbc = edited_gateway_dbc(&format!("crc{i}"), old, new);
        let e = validate(&format!("[dbc]\ngateway = \"{dbc}\"\n")).expect_err("must fail");
        assert!(e.contains(needle), "{new}: {e}");
        let _ = std::fs::remove_file(dbc);
    }
    // The same CRC written big-endian in the last byte (start bit 127, @0) is accepted.
    let dbc = edited_gateway_dbc(
        "crc-be",
        " SG_ Crc : 120|8@1+ (1,0) [0|255] \"\" JointNode1",
        " SG_ Crc : 127|8@0+ (1,0) [0|255] \"\" JointNode1",
    );
    validate(&format!("[dbc]\ngateway = \"{dbc}\"\n")).expect("big-endian CRC byte");
    let _ = std::fs::remove_file(dbc);
}

/// The builtin `Joint1_MotorEncoder` message.
const MOTOR1: &str = "BO_ 257 Joint1_MotorEncoder: 5 JointNode1
 SG_ Count : 0|24@1+ (1,0) [0|16777215] \"count\" Gateway
 SG_ Error : 24|1@1+ (1,0) [0|1] \"\" Gateway
 SG_ Warning : 25|1@1+ (1,0) [0|1] \"\" Gateway
 SG_ Counter : 32|8@1+ (1,0) [0|255] \"\" Gateway
";

/// An encoder's count must be an unsigned, unmultiplexed integer signal of at most 32 bits
/// (the absolute count): a signed, a 40-bit, a multiplexed or a float count is refused at validation, naming the
/// signal, instead of dropping the frames whose count does not read as one.
#[test]
fn an_encoder_count_that_is_not_an_unsigned_integer_of_32_bits_is_refused() {
    let signed = MOTOR1.replace(
        "Count : 0|24@1+ (1,0) [0|16777215]",
        "Count : 0|24@1- (1,0) [-8388608|8388607]",
    );
    let wide = "BO_ 257 Joint1_MotorEncoder: 8 JointNode1
 SG_ Count : 0|40@1+ (1,0) [0|1099511627775] \"count\" Gateway
 SG_ Error : 40|1@1+ (1,0) [0|1] \"\" Gateway
 SG_ Warning : 41|1@1+ (1,0) [0|1] \"\" Gateway
 SG_ Counter : 48|8@1+ (1,0) [0|255] \"\" Gateway
";
    let multiplexed = MOTOR1
        .replace(" SG_ Count :", " SG_ Count m1 :")
        .replace(" SG_ Warning :", " SG_ Warning M :");
    let float = "BO_ 257 Joint1_MotorEncoder: 8 JointNode1
 SG_ Count : 0|32@1+ (1,0) [0|16777215] \"count\" Gateway
 SG_ Error : 40|1@1+ (1,0) [0|1] \"\" Gateway
 SG_ Warning : 41|1@1+ (1,0) [0|1] \"\" Gateway
 SG_ Counter : 48|8@1+ (1,0) [0|255] \"\" Gateway

SIG_VALTYPE_ 257 Count : 1;
";
    for (i, new) in [signed.as_str(), wide, multiplexed.as_str(), float]
        .into_iter()
        .enumerate()
    {
        let dbc = edited_sensors_dbc(&format!("count{i}"), MOTOR1, new);
        let e = validate(&format!("[dbc]\nsensors = \"{dbc}\"\n")).expect_err("must fail");
        assert!(
            e.contains("`Joint1_MotorEncoder.Count` must be an unsigned, unmultiplexed integer signal of at most 32 bits"),
            "{new}: {e}"
        );
        let _ = std::fs::remove_file(dbc);
    }
    let dbc = edited_sensors_dbc("count-ok", MOTOR1, MOTOR1);
    validate(&format!("[dbc]\nsensors = \"{dbc}\"\n")).expect("the builtin layout");
    let _ = std::fs::remove_file(dbc);
}

/// A sensor frame whose bound signals cannot all be read (here the encoder's `Error` flag,
/// multiplexed by the `Warning` bit, which the frames leave 0) is counted `wrong_length`, as
/// a frame of another layout, and its data is not used (cargo-mutants: that count's `+=` as
/// `*=` passed).
#[test]
fn a_sensor_frame_without_one_of_its_signals_is_counted_wrong_length() {
    let v0 = default_validated();
    let sensors = crate::support::sensor_frames(&v0);
    let mux = MOTOR1
        .replace(" SG_ Error :", " SG_ Error m1 :")
        .replace(" SG_ Warning :", " SG_ Warning M :");
    let dbc = edited_sensors_dbc("mux", MOTOR1, &mux);
    let v = validate(&format!("[dbc]\nsensors = \"{dbc}\"\n")).expect("valid");
    let (_, s) = run(&v, &sensors);
    assert_eq!(s.frames.wrong_length, 50, "{s:?}");
    // The other sensors' frames and the enable frames.
    assert_eq!(s.frames.used, 50 * sensors.len() as u64);
    let _ = std::fs::remove_file(dbc);
}

#[test]
fn an_enable_message_without_its_signal_is_counted_wrong_length() {
    let v0 = default_validated();
    let sensors = crate::support::sensor_frames(&v0);
    let dbc = renamed_gateway_dbc("enable");
    let without_enable = RENAMES.replace("enable = \"DeadMan\"", "");
    let v = validate(&format!("[dbc]\ngateway = \"{dbc}\"\n{without_enable}"))
        .expect("the enable signal is optional");
    let (_, s) = run(&v, &sensors);
    assert_eq!(s.frames.wrong_length, 50);
    assert_eq!(s.frames.used, 50 * sensors.len() as u64);
    let _ = std::fs::remove_file(dbc);
}

/// An `AssistEnable` frame that is not the DBC's (one byte longer, or a remote frame of its
/// length) is counted `wrong_length` and not taken as an enable, even where its first byte
/// says `Enable = 1` (cargo-mutants: with the kind-and-length guard dropped, the longer frame
/// was used).
#[test]
fn an_enable_frame_of_the_wrong_length_or_kind_is_not_an_enable() {
    use hodo_can::frame::Frame;
    let v = default_validated();
    let en = v
        .gateway_db
        .message_by_name("AssistEnable")
        .expect("AssistEnable");
    let mut gw = Gateway::with_estimator(v.params.core(), TagEstimator::default());
    let mut out = Vec::new();
    let feed = |gw: &mut Gateway<TagEstimator>, frame: Frame, k: u64, out: &mut Vec<_>| {
        feed_frame(
            gw,
            &TimedFrame {
                time: Timestamp(1_000 * MS + k * MS),
                iface: v.gateway_iface,
                frame,
            },
            |o| out.push(o),
        );
    };
    let mut long = vec![0u8; en.len + 1];
    long[0] = 1; // Enable = 1
    feed(
        &mut gw,
        Frame::classic(en.id, &long).expect("frame"),
        0,
        &mut out,
    );
    feed(
        &mut gw,
        Frame::remote(en.id, en.len as u8).expect("frame"),
        1,
        &mut out,
    );
    let s = *gw.stats();
    assert_eq!((s.frames.wrong_length, s.frames.used), (2, 0), "{s:?}");
    // The DBC's own frame is used.
    let mut good = vec![0u8; en.len];
    good[0] = 1;
    feed(
        &mut gw,
        Frame::classic(en.id, &good).expect("frame"),
        2,
        &mut out,
    );
    let s = *gw.stats();
    assert_eq!((s.frames.wrong_length, s.frames.used), (2, 1), "{s:?}");
}

#[test]
fn unknown_keys_in_the_signal_tables_are_errors() {
    for table in [
        "estimates_signals",
        "interaction_force_signals",
        "status_signals",
        "assist_command_signals",
        "assist_enable_signals",
    ] {
        let e = GatewayConfig::parse(
            &format!("[roles.{table}]\nno_such_signal = \"X\"\n"),
            "t.toml",
        )
        .expect_err("unknown key");
        assert!(e.to_string().contains("no_such_signal"), "{table}: {e}");
    }
}
