//! `dump --csv`: one row per timestamp (frames with equal timestamps share a row), one column
//! per selected signal, the last value held.

use super::line::{write_value, LineRenderer, Show, Sig};
use hodo_can::frame::{FrameKind, TimedFrame, Timestamp};

/// CSV state: the columns, the held values, the pending row's timestamp.
#[derive(Debug)]
pub(super) struct Csv<'a> {
    /// `cols[db][msg]` → (signal, column) pairs.
    cols: Vec<Vec<Vec<(Sig<'a>, usize)>>>,
    /// The held text of each column.
    values: Vec<Vec<u8>>,
    /// Timestamp of the pending row.
    pub(super) row_time: Option<Timestamp>,
    /// Timestamp of the row written last (for `-t d`).
    pub(super) last_row_time: Option<Timestamp>,
    /// A value arrived since the last row was written.
    pub(super) dirty: bool,
}

impl<'a> Csv<'a> {
    /// Columns: every selected signal, database by database, message by message, in
    /// cantools' signal order.
    pub(super) fn new(lines: &LineRenderer<'a>) -> Self {
        let mut n = 0;
        let mut cols: Vec<Vec<Vec<(Sig<'a>, usize)>>> = Vec::with_capacity(lines.show.len());
        for (di, msgs) in lines.show.iter().enumerate() {
            let mut per_msg = Vec::with_capacity(msgs.len());
            for (mi, show) in msgs.iter().enumerate() {
                let sigs = match (show, lines.format(di, mi)) {
                    (Some(Show::All), Some(mf)) => {
                        Sig::all(mf, mf.message().display_order().iter().copied())
                    }
                    (Some(Show::Some(s)), _) => s.sigs.iter().map(|s| s.sig).collect(),
                    _ => Vec::new(),
                };
                per_msg.push(
                    sigs.into_iter()
                        .map(|s| {
                            n += 1;
                            (s, n - 1)
                        })
                        .collect(),
                );
            }
            cols.push(per_msg);
        }
        Self {
            cols,
            values: vec![Vec::new(); n],
            row_time: None,
            last_row_time: None,
            dirty: false,
        }
    }

    /// The header line: `time,Message.signal,...`.
    pub(super) fn header(&self, lines: &LineRenderer<'_>, out: &mut Vec<u8>) {
        let mut h = String::from("time");
        for (di, msgs) in self.cols.iter().enumerate() {
            for (mi, c) in msgs.iter().enumerate() {
                let Some(m) = lines.message(di, mi) else {
                    continue;
                };
                for (s, _) in c {
                    h.push(',');
                    h.push_str(&m.name);
                    h.push('.');
                    h.push_str(&s.signal.name);
                }
            }
        }
        h.push('\n');
        out.extend_from_slice(h.as_bytes());
    }

    /// Whether this frame updates columns: a data frame of a message with columns, of exactly
    /// the message's length. Its (database, message) indices.
    #[inline]
    pub(super) fn columns_of(
        &self,
        lines: &LineRenderer<'_>,
        tf: &TimedFrame,
    ) -> Option<(usize, usize)> {
        let (di, mi) = lines.lookup(&tf.frame)?;
        let cols = self.cols.get(di)?.get(mi)?;
        if cols.is_empty() || tf.frame.kind() != FrameKind::Data {
            return None;
        }
        let m = lines.message(di, mi)?;
        (tf.frame.len() == m.len).then_some((di, mi))
    }

    /// Hold the values of the frame's columns (`columns_of` gave `di`, `mi`) for the row at
    /// its timestamp.
    #[inline]
    pub(super) fn update(
        &mut self,
        lines: &LineRenderer<'_>,
        tf: &TimedFrame,
        di: usize,
        mi: usize,
    ) {
        let Some(m) = lines.message(di, mi) else {
            return;
        };
        // A data frame of exactly the message's length (`columns_of`): `reader` accepts it.
        let Ok(p) = m.reader(&tf.frame) else { return };
        self.row_time = Some(tf.time);
        for &(s, c) in &self.cols[di][mi] {
            let Some(v) = self.values.get_mut(c) else {
                continue;
            };
            v.clear();
            let _ = write_value(&s, &p, lines.raw, false, b"", v);
        }
        self.dirty = true;
    }

    /// Append the held values as the rest of a row (`,v1,v2,...`).
    #[inline]
    pub(super) fn push_values(&self, out: &mut Vec<u8>) {
        for v in &self.values {
            out.push(b',');
            out.extend_from_slice(v);
        }
    }
}
