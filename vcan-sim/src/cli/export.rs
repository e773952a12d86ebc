//! `--export-trajectory FILE.csv`: the commissioning procedure's timed joint set points, for a
//! lab's own robot controller to play (`crate::scenario::commissioning`).

use super::output::OutFile;
use super::{Failure, EXIT_OK, EXIT_SCENARIO};
use crate::scenario::commissioning::Program;
use crate::Scenario;
use std::path::Path;

/// Write the set points of `scenario`'s commissioning procedure at 1 kHz to `path` (`-`: the
/// standard output). A scenario without one is a scenario error (exit 3).
pub fn export_trajectory(scenario: &Scenario, path: &Path) -> Result<u8, Failure> {
    let s = &scenario.spec;
    let Some(c) = &s.trajectory.commissioning else {
        return Err(Failure::new(
            EXIT_SCENARIO,
            anyhow::anyhow!(
                "scenario `{}` has no commissioning procedure to export: use --scenario commissioning or a file with base = \"commissioning\"",
                s.name
            ),
        ));
    };
    let program = Program::new(s.robot, &s.trajectory.q0_rad, c).map_err(|what| {
        Failure::new(
            EXIT_SCENARIO,
            anyhow::anyhow!("scenario `{}`: commissioning: {what}", s.name),
        )
    })?;
    let mut out = OutFile::create(path, "trajectory CSV")?;
    program
        .write_csv(1000.0, &mut out)
        .map_err(|e| Failure::new(super::EXIT_IO, e))?;
    out.finish()?;
    Ok(EXIT_OK)
}
