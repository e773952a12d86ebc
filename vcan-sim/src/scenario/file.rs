//! Scenario files: TOML, every key optional, optionally over a built-in (`base = "case2"`);
//! errors carry the line and column of the culprit.

use super::{builtin_spec, known_names, validate, ScenarioSpec};
use crate::SimError;

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1);
    let column = text
        .get(line_start..offset)
        .map_or(offset - line_start, |s| s.chars().count())
        + 1;
    (line, column)
}

/// Position of the first `key =` assignment in the text (for validation errors), or 1:1.
fn locate_key(text: &str, key: &str) -> (usize, usize) {
    let mut off = 0;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix(key) {
            if rest.trim_start().starts_with('=') {
                return line_col(text, off + (line.len() - trimmed.len()));
            }
        }
        off += line.len();
    }
    (1, 1)
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Parse a TOML scenario; errors carry line and column.
pub fn parse_toml(text: &str, origin: &str) -> Result<ScenarioSpec, SimError> {
    parse_toml_with_base(text, origin, None)
}

/// As [`parse_toml`], starting from the built-in `base` when given (in place of the file's own
/// `base`): one robot file combines with `commissioning` and with `case2`.
pub fn parse_toml_with_base(
    text: &str,
    origin: &str,
    base: Option<&str>,
) -> Result<ScenarioSpec, SimError> {
    let bad = |(line, column): (usize, usize), what: String| SimError::BadScenarioFile {
        origin: origin.to_string(),
        line,
        column,
        what,
    };
    // Typed parse first: syntax, unknown keys and wrong types get the span of the culprit.
    let mut direct: ScenarioSpec = toml::from_str(text).map_err(|e| {
        let pos = e.span().map_or((1, 1), |s| line_col(text, s.start));
        bad(pos, e.message().trim().to_string())
    })?;
    if let Some(b) = base {
        direct.base = Some(b.to_string());
    }
    let mut spec = match &direct.base {
        None => direct,
        Some(base) => {
            let base_spec = builtin_spec(base).ok_or_else(|| {
                bad(
                    locate_key(text, "base"),
                    format!("unknown base scenario `{base}`; known: {}", known_names()),
                )
            })?;
            let mut table =
                toml::Table::try_from(&base_spec).map_err(|e| bad((1, 1), e.to_string()))?;
            let mut over: toml::Table =
                toml::from_str(text).map_err(|e| bad((1, 1), e.to_string()))?;
            over.remove("base");
            let named = over.contains_key("name");
            let timed = over.contains_key("duration_s");
            let q0_given = over
                .get("trajectory")
                .and_then(|t| t.as_table())
                .is_some_and(|t| t.contains_key("q0_rad"));
            merge(&mut table, over);
            let mut s = table
                .try_into::<ScenarioSpec>()
                .map_err(|e| bad((1, 1), e.to_string()))?;
            if !named {
                s.name = String::new();
            }
            // A changed commissioning procedure (or robot) has its own start and length.
            if let Some(c) = &s.trajectory.commissioning {
                if !q0_given {
                    let lim = super::commissioning::Limits::of(s.robot, c);
                    s.trajectory.q0_rad = lim.middle().as_slice()[..lim.n].to_vec();
                }
            }
            if !timed && s.trajectory.commissioning.is_some() {
                s.duration_s = super::builtin::commissioning_duration_s(&s);
            }
            s
        }
    };
    if spec.name == "custom" || spec.name.is_empty() {
        spec.name = std::path::Path::new(origin)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("custom")
            .to_string();
    }
    validate(&spec).map_err(|(key, what)| bad(locate_key(text, key), what))?;
    Ok(spec)
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn toml_errors_have_line_and_column() {
        let text = "base = \"case2\"\n[plant]\nmass_scale = \"heavy\"\n";
        match parse_toml(text, "x.toml") {
            Err(SimError::BadScenarioFile {
                line,
                column,
                origin,
                ..
            }) => {
                assert_eq!((origin.as_str(), line), ("x.toml", 3));
                assert!(column >= 1);
            }
            other => panic!("{other:?}"),
        }
        let text = "[plant]\nstiffness_nm_per_rad = [800.0, -1.0, 300.0]\n";
        match parse_toml(text, "y.toml") {
            Err(SimError::BadScenarioFile {
                line, column, what, ..
            }) => {
                assert_eq!((line, column), (2, 1), "{what}");
                assert!(what.contains("positive"));
            }
            other => panic!("{other:?}"),
        }
        let text = "[plant]\nunknown_key = 3\n";
        match parse_toml(text, "z.toml") {
            Err(SimError::BadScenarioFile { line, .. }) => assert_eq!(line, 2),
            other => panic!("{other:?}"),
        }
    }
    #[test]
    fn toml_base_merges() {
        let s = parse_toml(
            "base = \"case2\"\nduration_s = 3.0\n[faults]\ndrop = 0.01\n",
            "mine.toml",
        )
        .expect("valid");
        assert!(s.human.enabled);
        assert_eq!(s.duration_s, 3.0);
        assert_eq!(s.faults.drop, 0.01);
        assert_eq!(s.name, "mine");
        let s = parse_toml("[human]\nenabled = true\n", "dir/mine.toml").expect("valid");
        assert_eq!(s.name, "mine");
    }
}
