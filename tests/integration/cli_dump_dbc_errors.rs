//! `hodo-gateway dump` refuses DBC input that would silently lose or mislabel data: a signal
//! name repeated within a message, a frame id defined in two `--dbc` files, and names outside
//! ASCII (told as the character, line and column, not as the grammar's rules). Exit 3.

use crate::support;

use std::process::Output;
use support::TempDir;

const HEAD: &str = "VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: A\n\n";

fn dump(args: &[&str]) -> Output {
    support::dump_stdin(
        ["--log", "-"].iter().chain(args),
        b"(1.000000) can0 100#0000000000000000\n",
    )
}

fn fails(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    assert!(out.stdout.is_empty(), "{out:?}");
    String::from_utf8(out.stderr.clone()).unwrap()
}

#[test]
fn a_signal_name_repeated_within_a_message_is_an_error_naming_its_lines() {
    let dir = TempDir::new("dup-signal");
    let dbc = dir.write(
        "dup.dbc",
        format!(
            "{HEAD}BO_ 256 A: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n SG_ Y : 8|8@1+ (1,0) [0|0] \"\" A\n SG_ X : 16|8@1+ (1,0) [0|0] \"\" A\n"
        ),
    );
    let err = fails(&dump(&["--csv", "--dbc", dbc.to_str().unwrap()]));
    assert!(err.contains("dup.dbc"), "{err}");
    assert!(
        err.contains("lines 10 and 12: message A: two signals are named X"),
        "{err}"
    );
}

#[test]
fn one_frame_id_in_two_dbc_files_is_an_error_naming_both_files_and_lines() {
    let dir = TempDir::new("dup-id");
    let a = dir.write(
        "a.dbc",
        format!("{HEAD}BO_ 256 First: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" A\n"),
    );
    let b = dir.write(
        "b.dbc",
        format!(
            "{HEAD}BO_ 257 Other: 8 A\n SG_ Y : 0|8@1+ (1,0) [0|0] \"\" A\n\nBO_ 256 Second: 8 A\n SG_ Z : 0|8@1+ (1,0) [0|0] \"\" A\n"
        ),
    );
    let err = fails(&dump(&[
        "--dbc",
        a.to_str().unwrap(),
        "--dbc",
        b.to_str().unwrap(),
    ]));
    assert!(
        err.contains("frame id 100 is defined in two DBC files"),
        "{err}"
    );
    assert!(err.contains("a.dbc:9 (First)"), "{err}");
    assert!(err.contains("b.dbc:12 (Second)"), "{err}");
}

#[test]
fn a_name_outside_ascii_is_told_by_character_line_and_column() {
    let dir = TempDir::new("non-ascii");
    let dbc = dir.write(
        "na.dbc",
        format!("{HEAD}BO_ 256 Messé: 8 A\n SG_ X : 0|8@1+ (1,0) [0|0] \"°C\" A\n"),
    );
    let err = fails(&dump(&["--dbc", dbc.to_str().unwrap()]));
    assert!(
        err.contains("line 9, column 13: character 'é' (U+00E9) is not allowed"),
        "{err}"
    );
    assert!(!err.contains("expected"), "no list of grammar rules: {err}");
}
