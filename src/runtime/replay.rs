//! Offline replay: the same core over a candump log. Each log line's timestamp is the `now` of
//! its frame; deadlines that pass between two lines are handled at the deadline itself
//! ([`super::handle_deadlines_until`]); at the end the open cycles are closed at their deadlines
//! ([`super::flush_cycles`]). Output frames are written as candump lines on the gateway
//! interface named by the config; with `all`, the input lines are copied too (each before the
//! outputs it caused, after the outputs of the deadlines that passed before it).
//!
//! A jump in the log's time by more than `cycle.max_silence_ms` ends the gateway's session (the
//! core's rule, [`hodo_core::drive`]), and time that goes backward is counted: the summary says
//! how often and where first ([`ReplaySummary`]), for the caller to warn about. No input line
//! causes more than [`hodo_core::drive::MAX_OUTPUTS_PER_INPUT`] output frames.

use hodo_can::candump::{write_line, LogError, LogReader, ReadError};
use hodo_can::frame::TimedFrame;
use hodo_core::drive::{flush_cycles, handle_deadlines_until};
use hodo_core::{CycleEstimator, Gateway, TimeStep};
use std::io::{BufRead, Write};

/// Errors of a replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading or parsing the input log.
    #[error("{origin}: {source}")]
    Read {
        /// Input path.
        origin: String,
        /// Underlying error (names the line).
        #[source]
        source: ReadError,
    },
    /// Writing the output log.
    #[error("writing output: {0}")]
    Write(#[from] std::io::Error),
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ReplaySummary {
    /// Input frames read.
    pub frames_in: u64,
    /// Output frames written (not counting copied input frames).
    pub frames_out: u64,
    /// Malformed lines skipped (with `skip_bad`).
    pub skipped: u64,
    /// The first [`hodo_can::candump::SHOWN_BAD_LINES`] of them, with numbers and reasons.
    pub first_bad: Vec<LogError>,
    /// Lines read.
    pub lines: u64,
    /// Silences longer than `cycle.max_silence_ms` (each ended a session).
    pub silences: u64,
    /// The first of them: (line, length of the silence in ns).
    pub first_silence: Option<(u64, u64)>,
    /// Lines whose time is before that of an earlier line.
    pub backward: u64,
    /// The first of them: (line, how far back in ns).
    pub first_backward: Option<(u64, u64)>,
}

/// Replay options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReplayOptions {
    /// Also copy the input frames to the output.
    pub all: bool,
    /// Skip malformed lines instead of failing.
    pub skip_bad: bool,
}

/// Run `gw` over the log `input` (named `origin` in errors), writing to `out`. `progress` is
/// called every 65536 input frames with the number of frames so far.
///
/// Each output line is formatted on the stack and handed to `out` with one `write_all`: give
/// a buffered writer (the CLI uses a 1 MiB `BufWriter`), never a raw file or socket.
pub fn replay<E: CycleEstimator, R: BufRead, W: Write>(
    gw: &mut Gateway<E>,
    input: R,
    origin: &str,
    out: &mut W,
    opts: ReplayOptions,
    mut progress: impl FnMut(u64),
) -> Result<ReplaySummary, ReplayError> {
    let mut reader = LogReader::new(input, opts.skip_bad);
    let mut sum = ReplaySummary::default();
    let mut err: Option<std::io::Error> = None;
    loop {
        let tf = match reader.next_frame() {
            Ok(Some(tf)) => tf,
            Ok(None) => break,
            Err(source) => {
                return Err(ReplayError::Read {
                    origin: origin.to_string(),
                    source,
                })
            }
        };
        sum.frames_in += 1;
        if sum.frames_in & 0xFFFF == 0 {
            progress(sum.frames_in);
        }
        match gw.time_step(tf.time) {
            TimeStep::Forward => {}
            TimeStep::Silence { gap_ns } => {
                sum.silences += 1;
                sum.first_silence.get_or_insert((reader.line_no, gap_ns));
            }
            TimeStep::Backward { by_ns } => {
                sum.backward += 1;
                sum.first_backward.get_or_insert((reader.line_no, by_ns));
            }
        }
        handle_deadlines_until(gw, tf.time, &mut |o: TimedFrame| {
            sum.frames_out += 1;
            if let Err(e) = write_line(out, &o) {
                err.get_or_insert(e);
            }
        });
        gw.handle_frame(tf.time, &tf);
        if opts.all {
            write_line(out, &tf)?;
        }
        while let Some(o) = gw.poll_transmit() {
            sum.frames_out += 1;
            write_line(out, &o)?;
        }
        if let Some(e) = err.take() {
            return Err(e.into());
        }
    }
    flush_cycles(gw, |o| {
        sum.frames_out += 1;
        if let Err(e) = write_line(out, &o) {
            err.get_or_insert(e);
        }
    });
    if let Some(e) = err.take() {
        return Err(e.into());
    }
    out.flush()?;
    sum.skipped = reader.skipped;
    sum.lines = reader.line_no;
    sum.first_bad = reader.first_bad;
    Ok(sum)
}
