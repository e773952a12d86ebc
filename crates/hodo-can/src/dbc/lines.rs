//! Positions in DBC text (1-based lines and columns) for error messages.

use crate::frame::CanId;

/// The first character outside ASCII on line `line` (1-based) of `text`, outside double
/// quotes (comments and units may hold any text), with its 1-based column.
pub(super) fn non_ascii_on_line(text: &str, line: usize) -> Option<(usize, char)> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    let mut quoted = false;
    for (col, ch) in l.chars().enumerate() {
        if ch == '"' {
            quoted = !quoted;
        } else if !ch.is_ascii() && !quoted {
            return Some((col + 1, ch));
        }
    }
    None
}

/// The DBC id of `id` as a `BO_` line writes it (bit 31 set for extended ids).
fn dbc_raw_id(id: CanId) -> u64 {
    match id {
        CanId::Standard(r) => u64::from(r),
        CanId::Extended(r) => u64::from(r) | (1 << 31),
    }
}

/// The 1-based line of the `BO_` line of message `id` in `text`.
pub(super) fn message_line(text: &str, id: CanId) -> Option<usize> {
    let raw = dbc_raw_id(id);
    text.lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix("BO_ ")
                .and_then(|r| r.split_whitespace().next())
                .and_then(|i| i.parse::<u64>().ok())
                == Some(raw)
        })
        .map(|i| i + 1)
}

/// The 1-based lines of the `SG_` lines named `name` of message `id` in `text`.
pub(super) fn signal_lines(text: &str, id: CanId, name: &str) -> Vec<usize> {
    let Some(start) = message_line(text, id) else {
        return Vec::new();
    };
    text.lines()
        .enumerate()
        .skip(start)
        .map_while(|(i, l)| l.trim_start().strip_prefix("SG_ ").map(|r| (i, r)))
        .filter(|(_, r)| r.split_whitespace().next() == Some(name))
        .map(|(i, _)| i + 1)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `BO_` lines write extended ids with bit 31 set; the lookup finds both kinds
    /// (cargo-mutants: `| (1 << 31)` as `&` found no extended id, so the two-files error lost
    /// its line numbers for them).
    #[test]
    fn message_line_finds_standard_and_extended_ids() {
        let text = "VERSION \"\"\n\nBO_ 16 A: 1 N\nBO_ 2550136833 B: 8 N\n";
        assert_eq!(message_line(text, CanId::Standard(16)), Some(3));
        assert_eq!(message_line(text, CanId::Extended(0x1800_0001)), Some(4));
        assert_eq!(message_line(text, CanId::Extended(16)), None);
    }
}
