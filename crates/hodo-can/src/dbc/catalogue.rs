//! Several DBC files (one per bus) searched together, and `*`/`?` glob filters on
//! `Message` or `Message.signal` names (for `dump --filter 'Joint2*'`).

use super::{Database, Message, SignalId};
#[cfg(feature = "parse")]
use super::{DbcEncoding, DbcError};
use crate::frame::CanId;
#[cfg(feature = "parse")]
use std::path::Path;

/// Simple glob: `*` matches any run of characters (also empty), `?` exactly one; everything
/// else literally, case-sensitive. No allocation; linear-time backtracking on the last `*`.
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: &[u8] = pattern.as_bytes();
    let t: &[u8] = text.as_bytes();
    // Work on chars for `?` over UTF-8: compare by char boundaries.
    let (pc, tc): (Vec<char>, Vec<char>) = if p.is_ascii() && t.is_ascii() {
        return glob_bytes(p, t);
    } else {
        (pattern.chars().collect(), text.chars().collect())
    };
    glob_generic(&pc, &tc)
}

fn glob_bytes(p: &[u8], t: &[u8]) -> bool {
    glob_generic(p, t)
}

fn glob_generic<T: PartialEq + Copy + IsStar>(p: &[T], t: &[T]) -> bool {
    let (mut pi, mut ti) = (0usize, 0usize);
    let mut star: Option<(usize, usize)> = None;
    while ti < t.len() {
        if pi < p.len() && p[pi].is_star() {
            star = Some((pi, ti));
            pi += 1;
        } else if pi < p.len() && (p[pi].is_question() || p[pi] == t[ti]) {
            pi += 1;
            ti += 1;
        } else if let Some((sp, st)) = star {
            pi = sp + 1;
            ti = st + 1;
            star = Some((sp, st + 1));
        } else {
            return false;
        }
    }
    while pi < p.len() && p[pi].is_star() {
        pi += 1;
    }
    pi == p.len()
}

trait IsStar {
    fn is_star(&self) -> bool;
    fn is_question(&self) -> bool;
}
impl IsStar for u8 {
    fn is_star(&self) -> bool {
        *self == b'*'
    }
    fn is_question(&self) -> bool {
        *self == b'?'
    }
}
impl IsStar for char {
    fn is_star(&self) -> bool {
        *self == '*'
    }
    fn is_question(&self) -> bool {
        *self == '?'
    }
}

/// One filter pattern: `Msg` (glob on message names: all its signals) or `Msg.sig`
/// (glob on message names and on signal names).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Pattern {
    message: String,
    signal: Option<String>,
}

/// A set of `Message` / `Message.signal` glob patterns; empty = everything.
///
/// `SignalFilter::new(["Joint2*"])` selects every message whose name matches `Joint2*` with
/// all of its signals; `"*.Counter"` selects only the `Counter` signal of every message;
/// `"Joint?_Estimates.Hodo*"` the HODO signals of the three joints. A frame is shown when its
/// message is selected; of a selected message, the selected signals are shown.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SignalFilter {
    patterns: Vec<Pattern>,
}

impl SignalFilter {
    /// From patterns as given on a command line.
    pub fn new<I, S>(patterns: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<str>,
    {
        let patterns = patterns
            .into_iter()
            .map(|p| {
                let p = p.as_ref();
                match p.split_once('.') {
                    Some((m, s)) => Pattern {
                        message: m.to_string(),
                        signal: Some(s.to_string()),
                    },
                    None => Pattern {
                        message: p.to_string(),
                        signal: None,
                    },
                }
            })
            .collect();
        Self { patterns }
    }
    /// No patterns: everything is selected.
    pub fn is_empty(&self) -> bool {
        self.patterns.is_empty()
    }
    /// Whether any signal of this message is selected.
    pub fn message_selected(&self, m: &Message) -> bool {
        self.is_empty()
            || self
                .patterns
                .iter()
                .any(|p| glob_match(&p.message, &m.name))
    }
    /// Whether the message is selected as a whole: no filter, or a pattern without `.signal`
    /// matches its name (for a message without signals, which no signal pattern can select).
    pub fn whole_message_selected(&self, m: &Message) -> bool {
        self.is_empty()
            || self
                .patterns
                .iter()
                .any(|p| p.signal.is_none() && glob_match(&p.message, &m.name))
    }
    /// Whether this signal of this message is selected.
    pub fn signal_selected(&self, m: &Message, sig: SignalId) -> bool {
        let Some(s) = m.signals.get(sig.0) else {
            return false;
        };
        self.is_empty()
            || self.patterns.iter().any(|p| {
                glob_match(&p.message, &m.name)
                    && p.signal.as_deref().is_none_or(|g| glob_match(g, &s.name))
            })
    }
}

/// The DBC files of all buses, searched together.
#[derive(Debug, Clone, Default)]
pub struct Catalogue {
    /// One database per file, in load order.
    pub databases: Vec<Database>,
}

impl Catalogue {
    /// From already parsed databases.
    pub fn new(databases: Vec<Database>) -> Self {
        Self { databases }
    }
    /// The project's builtin DBC files ([`super::BUILTIN_DBC`]).
    #[cfg(feature = "parse")]
    pub fn builtin() -> Result<Self, DbcError> {
        Database::builtin().map(Self::new)
    }
    #[cfg(feature = "parse")]
    /// Load DBC files searched together (one bus): a frame id defined in two of them is an
    /// error naming both files and lines, as a lookup by id would find only the first.
    pub fn load<P: AsRef<Path>>(paths: &[P]) -> Result<Self, DbcError> {
        Self::load_with(paths, DbcEncoding::Auto)
    }
    #[cfg(feature = "parse")]
    /// [`Catalogue::load`] with the files' text in `encoding` ([`DbcEncoding::Cp1252`]: as
    /// cantools reads them).
    pub fn load_with<P: AsRef<Path>>(paths: &[P], encoding: DbcEncoding) -> Result<Self, DbcError> {
        let cat = paths
            .iter()
            .map(|p| Database::load_with(p.as_ref(), encoding))
            .collect::<Result<Vec<_>, _>>()
            .map(Self::new)?;
        if let Some(&id) = cat.ids_in_several_files().first() {
            let at = |d: &Database| {
                let m = d.message_by_id(id).map_or("", |m| m.name.as_str());
                let line = std::fs::read(&d.origin)
                    .ok()
                    .map(|b| String::from_utf8_lossy(&b).into_owned())
                    .and_then(|t| super::lines::message_line(&t, id));
                match line {
                    Some(l) => format!("{}:{l} ({m})", d.origin),
                    None => format!("{} ({m})", d.origin),
                }
            };
            let mut files = cat
                .databases
                .iter()
                .filter(|d| d.message_by_id(id).is_some());
            if let (Some(a), Some(b)) = (files.next(), files.next()) {
                return Err(DbcError::Invalid {
                    origin: a.origin.clone(),
                    detail: format!(
                        "frame id {id} is defined in two DBC files: {} and {}",
                        at(a),
                        at(b)
                    ),
                });
            }
        }
        Ok(cat)
    }
    /// The first database (in load order) with a message of this id, and that message.
    pub fn message_by_id(&self, id: CanId) -> Option<(&Database, &Message)> {
        self.databases
            .iter()
            .find_map(|d| d.message_by_id(id).map(|m| (d, m)))
    }
    /// The first database with a message of this name, and that message.
    pub fn message_by_name(&self, name: &str) -> Option<(&Database, &Message)> {
        self.databases
            .iter()
            .find_map(|d| d.message_by_name(name).map(|m| (d, m)))
    }
    /// Every (database, message) whose message is selected by `filter`.
    pub fn messages_matching<'a>(
        &'a self,
        filter: &'a SignalFilter,
    ) -> impl Iterator<Item = (&'a Database, &'a Message)> + 'a {
        self.databases.iter().flat_map(move |d| {
            d.messages
                .iter()
                .filter(|m| filter.message_selected(m))
                .map(move |m| (d, m))
        })
    }
    /// Ids that appear in more than one database (the same id on two buses is legal, but a
    /// lookup by id alone then finds the first).
    pub fn ids_in_several_files(&self) -> Vec<CanId> {
        let mut ids: Vec<CanId> = self
            .databases
            .iter()
            .flat_map(|d| d.messages.iter().map(|m| m.id))
            .collect();
        ids.sort();
        let mut dups: Vec<CanId> = ids
            .windows(2)
            .filter(|w| w[0] == w[1])
            .map(|w| w[0])
            .collect();
        dups.dedup();
        dups
    }
}

#[cfg(test)]
mod tests {
    use super::glob_match;

    /// An id defined in two databases is reported once; ids of one database are not
    /// (cargo-mutants: `ids_in_several_files` as an empty list passed, `Catalogue::load`'s
    /// error being tested only through the CLI).
    #[cfg(feature = "parse")]
    #[test]
    fn ids_in_several_files_lists_the_shared_ones() {
        use super::{Catalogue, Database};
        use crate::frame::CanId;
        let db = |ids: &[u32], origin: &str| {
            let mut text = String::from("VERSION \"\"\nBU_: N\n");
            for id in ids {
                text.push_str(&format!(
                    "BO_ {id} M{id}: 1 N\n SG_ X : 0|8@1+ (1,0) [0|0] \"\" N\n"
                ));
            }
            Database::parse(&text, origin).expect("valid")
        };
        let cat = Catalogue::new(vec![
            db(&[0x10, 0x20, 0x30], "a.dbc"),
            db(&[0x20, 0x40], "b.dbc"),
        ]);
        assert_eq!(cat.ids_in_several_files(), [CanId::Standard(0x20)]);
        assert!(Catalogue::new(vec![db(&[0x10, 0x20], "a.dbc")])
            .ids_in_several_files()
            .is_empty());
    }

    #[test]
    fn globs() {
        assert!(glob_match("Joint2*", "Joint2_Estimates"));
        assert!(!glob_match("Joint2*", "Joint1_Estimates"));
        assert!(glob_match("Joint?_Estimates", "Joint3_Estimates"));
        assert!(!glob_match("Joint?_Estimates", "Joint10_Estimates"));
        assert!(glob_match("*", ""));
        assert!(glob_match("*Accel*", "HodoAccelRaw"));
        assert!(glob_match("a*b*c", "aXXbYYbc"));
        assert!(!glob_match("a*b*c", "aXXbYYb"));
        assert!(glob_match("Exact", "Exact"));
        assert!(!glob_match("Exact", "exact"));
        assert!(glob_match("µ?", "µs"));
        // `?` is one character, not one byte, also when only the text is non-ASCII.
        assert!(glob_match("?", "µ") && glob_match("T?", "Tµ"));
        assert!(!glob_match("??", "µ"));
        // `*` in a non-ASCII pattern (matched by characters; cargo-mutants: the character
        // form's `is_star` as `false` passed, only `?` being tested there).
        assert!(glob_match("µ*", "µm/s") && glob_match("*µ", "xµ") && !glob_match("µ*", "m"));
    }
}
