//! What `export` says when messages of the selection never came: which ones, and, for the
//! CSV (rows only once every column has a value, so none at all then), the `--filter` that
//! gives rows.

use hodo_can::dbc::glob_match;

/// A message of the catalogue, for [`filters_that_give_rows`].
#[derive(Debug, Clone)]
pub struct Entry<'a> {
    /// Its name.
    pub name: &'a str,
    /// Its signals' names.
    pub signals: Vec<&'a str>,
    /// A frame of it came (every selected signal had a value).
    pub came: bool,
}

/// One `--filter` pattern: a message glob, and a signal glob when it has a `.`.
fn split(p: &str) -> (&str, Option<&str>) {
    match p.split_once('.') {
        Some((m, s)) => (m, Some(s)),
        None => (p, None),
    }
}

/// Whether pattern `(m, s)` selects any signal of `e`.
fn selects((m, s): (&str, Option<&str>), e: &Entry<'_>) -> bool {
    glob_match(m, e.name) && s.is_none_or(|s| e.signals.iter().any(|n| glob_match(s, n)))
}

/// The `--filter` arguments that select, of what `patterns` (the user's filter; none =
/// everything) selects in `catalogue`, only the messages that came, with the same signals: a
/// pattern that selects no missing message is kept as given; one that does is replaced by the
/// messages it selects that came, several sharing a word prefix (`Joint1_MotorEncoder`,
/// `Joint2_Estimates`… → `Joint*`) as one glob when that glob selects only messages the pattern
/// selects and that came. Empty when none came.
pub fn filters_that_give_rows(catalogue: &[Entry<'_>], patterns: &[String]) -> Vec<String> {
    let all = [String::from("*")];
    let patterns = if patterns.is_empty() {
        &all[..]
    } else {
        patterns
    };
    let mut out: Vec<String> = Vec::new();
    for p in patterns {
        let pat = split(p);
        let matched: Vec<&Entry<'_>> = catalogue.iter().filter(|e| selects(pat, e)).collect();
        if matched.iter().all(|e| e.came) {
            if !matched.is_empty() {
                out.push(p.clone());
            }
            continue;
        }
        for e in &matched {
            let with_sig = |m: &str| match pat.1 {
                Some(s) => format!("{m}.{s}"),
                None => m.to_string(),
            };
            if !e.came || out.iter().any(|g| selects(split(g), e)) {
                continue;
            }
            let glob = prefixes(e.name)
                .map(|pre| with_sig(&format!("{pre}*")))
                .find(|g| {
                    let hits: Vec<_> = catalogue.iter().filter(|c| selects(split(g), c)).collect();
                    hits.len() >= 2 && hits.iter().all(|c| c.came && selects(pat, c))
                })
                .unwrap_or_else(|| with_sig(e.name));
            out.push(glob);
        }
    }
    let mut seen = std::collections::HashSet::new();
    out.retain(|f| seen.insert(f.clone()));
    out
}

/// The word prefixes of `name`, shortest first: `Joint1_MotorEncoder` → `Joint`, `Joint1`,
/// `Joint1_`, `Joint1_Motor`.
fn prefixes(name: &str) -> impl Iterator<Item = &str> {
    let b = name.as_bytes();
    (1..b.len()).filter_map(move |i| {
        let (prev, here) = (b[i - 1], b[i]);
        let boundary = (here.is_ascii_digit() && !prev.is_ascii_digit())
            || (prev.is_ascii_digit() && !here.is_ascii_digit())
            || prev == b'_'
            || (here.is_ascii_uppercase() && prev.is_ascii_lowercase());
        boundary.then(|| &name[..i])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Messages of a sensor-only simulated log: (name, signals, came).
    fn sim() -> Vec<Entry<'static>> {
        [
            ("Joint1_MotorEncoder", &["Position", "Counter"][..], true),
            ("Joint1_Estimates", &["HodoAccel", "Counter"][..], true),
            ("Joint2_MotorEncoder", &["Position", "Counter"][..], true),
            ("Joint2_Estimates", &["HodoAccel", "Counter"][..], true),
            ("InteractionForce", &["Fx", "Counter"][..], true),
            ("AssistEnable", &["Enable"][..], false),
            ("AssistCommand", &["Level", "Counter"][..], false),
            ("GatewayStatus", &["Fault", "Counter"][..], true),
        ]
        .into_iter()
        .map(|(name, signals, came)| Entry {
            name,
            signals: signals.to_vec(),
            came,
        })
        .collect()
    }

    fn hint(c: &[Entry<'_>], p: &[&str]) -> Vec<String> {
        let p: Vec<String> = p.iter().map(|s| s.to_string()).collect();
        filters_that_give_rows(c, &p)
    }

    #[test]
    fn without_a_filter_the_messages_that_came_as_globs() {
        let c = sim();
        assert_eq!(
            hint(&c, &[]),
            ["Joint*", "InteractionForce", "GatewayStatus"]
        );
        // Every message came: the filter stays `*`.
        assert_eq!(hint(&c[..5], &[]), ["*"]);
    }

    #[test]
    fn a_pattern_without_missing_messages_is_kept_and_signal_globs_carried() {
        let c = sim();
        assert_eq!(hint(&c, &["Joint2*", "*.Enable"]), ["Joint2*"]);
        assert_eq!(
            hint(&c, &["*.Counter"]),
            [
                "Joint*.Counter",
                "InteractionForce.Counter",
                "GatewayStatus.Counter"
            ]
        );
    }

    #[test]
    fn a_glob_never_selects_more_than_the_pattern_did() {
        let mut c = sim();
        c.push(Entry {
            name: "Joint3_Estimates",
            signals: vec!["HodoAccel"],
            came: false,
        });
        // `Joint*` would add the motor encoders and the missing Joint3_Estimates.
        assert_eq!(
            hint(&c, &["*_Estimates"]),
            ["Joint1_Estimates", "Joint2_Estimates"]
        );
        // Nor a missing message: `A*` would select AssistEnable.
        let mut c = sim();
        c.push(Entry {
            name: "AssistLevel",
            signals: vec!["Level"],
            came: true,
        });
        assert_eq!(hint(&c, &["A*", "Int*"]), ["AssistLevel", "Int*"]);
    }
}
