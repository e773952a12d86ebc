#!/bin/sh
# Regenerate the runtime fixtures under tests/data/runtime/ (run from the repository root).
#  - case2_faults_300ms.log: 300 ms of vcan-sim's case2-faults (missing, duplicated, late,
#    invalid frames), seed 11 — the input of tests/integration/cli_replay.rs.
#  - bad_*.toml: invalid configs for tests/integration/cli_check_config.rs (the expected line:column are in
#    the test).
set -eu
cargo run -q -p vcan-sim -- --scenario case2-faults --seed 11 --duration 0.3 --log tests/data/runtime/case2_faults_300ms.log
