//! `dump --csv`: one row per timestamp (frames with equal timestamps share a row), one column
//! per selected signal, the last value held.
//!
//! `dump --csv --period P` ([`PeriodGrid`], shared with `export`): one row per period instead,
//! on the grid of multiples of P (in absolute time, so that two dumps of the same bus line up). The row of the period
//! `[k·P, (k+1)·P)` is stamped `k·P` and holds, for each column, the last value received before
//! `(k+1)·P`: the value of the period's last frame, or, when none came in it, the last earlier
//! one (forward fill). Rows start with the first period by which every column has had a value,
//! so no row has an empty cell (a column that never gets one means no row at all: the caller
//! warns). Every period from there to the last frame's is written, also when no frame came in
//! it. A frame earlier than the current period (time going backward by less than the silence)
//! counts in the current one, and is counted ([`Silences::backward`]) for the caller to warn.
//!
//! # Silences
//! The grid covers the data, not the span of the timestamps: a frame more than the silence S
//! (at least P) after the latest time of the grid, or more than S
//! before it (a jump back), ends the grid with the period of that latest time, as the end of
//! the log does. The grid starts again at the frame's own period, and its rows start again
//! once every column has had a value after the silence (a value from before it is not carried
//! over). The printer counts the silences and keeps the first ([`Silences`]) for the caller
//! to report. So the rows between two frames are at most `(S + P) / P`, and a log of `n` frames
//! gives at most `n · (S / P + 2)` rows whatever its timestamps (one stray line a day later
//! adds no row of its own unless it fills every column).
use super::grid::PeriodGrid;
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
    /// Per column: a value has arrived (since the last silence, with `--period`).
    pub(super) filled: Vec<bool>,
    /// Per column: a value has arrived at all.
    ever_filled: Vec<bool>,
    /// Columns still without a value.
    pub(super) unfilled: usize,
    /// `--period`: one row per period.
    pub(super) period: Option<PeriodGrid>,
}

/// The silences a `--period` dump met (module doc): how many, and the first one; and the
/// frames earlier than their grid's current period (time going back by less than the silence),
/// which count in that period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Silences {
    /// Silences that ended the grid.
    pub count: u64,
    /// The first: (the latest time of the grid it ended, the time of the frame after it).
    pub first: Option<(Timestamp, Timestamp)>,
    /// Frames before the start of the current period, counted in it.
    pub backward: u64,
    /// The most such a frame was before the start of its period (ns).
    pub backward_max_ns: u64,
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
            filled: vec![false; n],
            ever_filled: vec![false; n],
            unfilled: n,
            period: None,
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
            if let Some(f) = self.filled.get_mut(c) {
                if !*f {
                    *f = true;
                    self.unfilled -= 1;
                    if let Some(e) = self.ever_filled.get_mut(c) {
                        *e = true;
                    }
                }
            }
        }
        self.dirty = true;
    }

    /// Names of the columns that never had a value (`Message.signal`).
    pub(super) fn unfilled_names(&self, lines: &LineRenderer<'_>) -> Vec<String> {
        let mut out = Vec::new();
        for (di, msgs) in self.cols.iter().enumerate() {
            for (mi, c) in msgs.iter().enumerate() {
                let Some(m) = lines.message(di, mi) else {
                    continue;
                };
                for (s, col) in c {
                    if !self.ever_filled.get(*col).copied().unwrap_or(true) {
                        out.push(format!("{}.{}", m.name, s.signal.name));
                    }
                }
            }
        }
        out
    }

    /// Forget which columns had a value (after a silence: rows wait for every column again).
    pub(super) fn unfill(&mut self) {
        self.filled.iter_mut().for_each(|f| *f = false);
        self.unfilled = self.filled.len();
        self.dirty = false;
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
