//! The README's exit-code table is the code's: every `EXIT_*` constant of the CLI
//! (`src/cli/mod.rs`) has its row with that code, no row is without a constant, and `--help`
//! lists the same codes.

use crate::support;

use std::collections::BTreeSet;

/// The codes of the README's `## Exit codes` table.
fn readme_codes() -> BTreeSet<u8> {
    let readme = include_str!("../../README.md");
    let table = readme
        .split("## Exit codes")
        .nth(1)
        .expect("README has an exit-code section");
    table
        .lines()
        .take_while(|l| !l.starts_with("## "))
        .filter_map(|l| l.strip_prefix("| "))
        .filter_map(|l| l.split(' ').next()?.parse().ok())
        .collect()
}

#[test]
fn the_readme_exit_code_table_is_the_codes_of_the_cli() {
    let src = include_str!("../../src/cli/mod.rs");
    let code: BTreeSet<u8> = src
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub const EXIT_"))
        .filter_map(|l| l.split_once(": u8 = "))
        .map(|(_, v)| v.trim_end_matches(';').parse().expect("a code"))
        .collect();
    assert_eq!(code.len(), 6, "{code:?}");
    assert_eq!(readme_codes(), code);
    let help = support::hodo_gateway().arg("--help").output().expect("run");
    let help = String::from_utf8_lossy(&help.stdout);
    let listed: BTreeSet<u8> = help
        .split("Exit codes:")
        .nth(1)
        .expect("--help lists the exit codes")
        .split(',')
        .filter_map(|p| p.split_whitespace().next()?.parse().ok())
        .collect();
    assert_eq!(listed, code, "{help}");
}
