//! `report`'s input: the logs merged by time, the interface rule, recorded or replayed
//! estimates, and the truth CSV.

use super::super::replay::Counting;
use super::super::{ExitError, EXIT_BAD_INPUT, EXIT_IO};
use hodo_can::candump::ReadError;
use hodo_can::frame::TimedFrame;
use hodo_can::logs::LogInput;
use hodo_core::drive::{flush_cycles, handle_deadlines_until};
use hodo_core::Gateway;
use hodo_gateway::config::ValidatedConfig;
use hodo_gateway::runtime::replay::IfaceMap;
use hodo_report::{Recording, TruthRow};
use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

/// Frames looked at to decide whether the logs hold the gateway's estimates.
pub const PEEK_FRAMES: usize = 10_000;

/// One log with its next frame.
struct Source {
    name: String,
    reader: LogInput<Box<dyn BufRead>>,
    next: Option<TimedFrame>,
    ifaces: IfaceMap,
}

/// The logs merged by time (ties: the earlier log on the command line first), each through
/// its own interface rule.
pub struct Merged {
    sources: Vec<Source>,
    /// Bytes read so far, all logs.
    pub bytes: Arc<AtomicU64>,
    /// Total bytes of the logs (0 when unknown).
    pub total_bytes: u64,
    /// Frames taken.
    pub frames: u64,
    /// Frames taken per CAN id (raw).
    pub id_counts: std::collections::HashMap<u32, u64>,
}

fn read_err(name: &str, e: ReadError) -> anyhow::Error {
    let code = if matches!(e, ReadError::Io(_)) {
        EXIT_IO
    } else {
        EXIT_BAD_INPUT
    };
    ExitError::new(code, format!("{name}: {e}")).into()
}

impl Merged {
    /// Open the logs (`-` = standard input, at most once).
    pub fn open(paths: &[std::path::PathBuf], v: &ValidatedConfig) -> anyhow::Result<Self> {
        let bytes = Arc::new(AtomicU64::new(0));
        let mut sources = Vec::new();
        let mut total = 0;
        for p in paths {
            let (name, inner): (String, Box<dyn Read>) = if p.as_os_str() == "-" {
                ("<stdin>".into(), Box::new(std::io::stdin()))
            } else {
                let name = p.display().to_string();
                let f = std::fs::File::open(p)
                    .map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?;
                total += f.metadata().map(|m| m.len()).unwrap_or(0);
                (name, Box::new(f))
            };
            let counted: Box<dyn BufRead> = Box::new(BufReader::with_capacity(
                1 << 20,
                Counting {
                    inner,
                    bytes: Arc::clone(&bytes),
                },
            ));
            let mut reader =
                LogInput::open(counted, false).map_err(|e| read_err(&name, ReadError::Io(e)))?;
            let mut ifaces = IfaceMap::new(v.sensors_iface, v.gateway_iface);
            let next = next_taken(&mut reader, &mut ifaces).map_err(|e| read_err(&name, e))?;
            sources.push(Source {
                name,
                reader,
                next,
                ifaces,
            });
        }
        Ok(Self {
            sources,
            bytes,
            total_bytes: total,
            frames: 0,
            id_counts: std::collections::HashMap::new(),
        })
    }

    /// The next frame in time order.
    pub fn next_frame(&mut self) -> anyhow::Result<Option<TimedFrame>> {
        let Some(k) = self
            .sources
            .iter()
            .enumerate()
            .filter_map(|(k, s)| s.next.map(|f| (k, f.time)))
            .min_by_key(|&(k, t)| (t, k))
            .map(|(k, _)| k)
        else {
            return Ok(None);
        };
        let s = &mut self.sources[k];
        let out = s.next.take();
        s.next = next_taken(&mut s.reader, &mut s.ifaces).map_err(|e| read_err(&s.name, e))?;
        self.frames += 1;
        if let Some(f) = &out {
            *self.id_counts.entry(f.frame.id().raw()).or_insert(0) += 1;
        }
        Ok(out)
    }

    /// The interface warnings, one per log that needs one.
    pub fn warnings(&self) -> Vec<String> {
        self.sources
            .iter()
            .filter_map(|s| s.ifaces.warning("report: ", &s.name))
            .collect()
    }
}

fn next_taken(
    r: &mut LogInput<Box<dyn BufRead>>,
    m: &mut IfaceMap,
) -> Result<Option<TimedFrame>, ReadError> {
    while let Some(f) = r.next_frame()? {
        if m.accept(&f.iface) {
            return Ok(Some(f));
        }
    }
    Ok(None)
}

/// Where the estimates came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The logs' own `Joint*_Estimates` frames.
    Recorded,
    /// The core run over the logs' sensor frames (as `replay`).
    Replayed,
}

impl Mode {
    /// As written in the report.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Recorded => "recorded",
            Mode::Replayed => "replayed",
        }
    }
}

/// Feed every frame of `logs` to `sink` in time order: the recorded estimates when one of the
/// first [`PEEK_FRAMES`] frames is an estimates frame of the config's joints, else the sensor
/// frames through the core, with the frames it emits (as `replay --all`). `tick` is called
/// every 65536 frames and stops the feed when it returns true (a signal came). An error of
/// `sink` ends the feed with it.
pub fn feed(
    logs: &mut Merged,
    v: &ValidatedConfig,
    mut sink: impl FnMut(&TimedFrame) -> anyhow::Result<()>,
    mut tick: impl FnMut(&Merged) -> bool,
) -> anyhow::Result<Mode> {
    let est_ids: Vec<_> = v
        .roles
        .joints
        .iter()
        .filter_map(|j| v.gateway_db.message_by_name(&j.estimates).map(|m| m.id))
        .collect();
    let mut peek = Vec::with_capacity(PEEK_FRAMES);
    while peek.len() < PEEK_FRAMES {
        match logs.next_frame()? {
            Some(f) => peek.push(f),
            None => break,
        }
    }
    let recorded = peek.iter().any(|f| est_ids.contains(&f.frame.id()));
    let mut buffered = peek.into_iter();
    let mut next = |logs: &mut Merged| -> anyhow::Result<Option<TimedFrame>> {
        match buffered.next() {
            Some(f) => Ok(Some(f)),
            None => logs.next_frame(),
        }
    };
    let mut n: u64 = 0;
    if recorded {
        while let Some(f) = next(logs)? {
            sink(&f)?;
            n += 1;
            if n & 0xFFFF == 0 && tick(logs) {
                break;
            }
        }
        return Ok(Mode::Recorded);
    }
    let mut gw = Gateway::new(&v.params);
    // The first error of the sink in a callback of the core, returned after it.
    let mut failed: Option<anyhow::Error> = None;
    let mut emit = |o: &TimedFrame, failed: &mut Option<anyhow::Error>| {
        if failed.is_none() {
            if let Err(e) = sink(o) {
                *failed = Some(e);
            }
        }
    };
    while let Some(tf) = next(logs)? {
        let _ = gw.time_step(tf.time);
        handle_deadlines_until(&mut gw, tf.time, &mut |o: TimedFrame| emit(&o, &mut failed));
        emit(&tf, &mut failed);
        gw.handle_frame(tf.time, &tf);
        while let Some(o) = gw.poll_transmit() {
            emit(&o, &mut failed);
        }
        if let Some(e) = failed.take() {
            return Err(e);
        }
        n += 1;
        if n & 0xFFFF == 0 && tick(logs) {
            break;
        }
    }
    flush_cycles(&mut gw, |o| emit(&o, &mut failed));
    match failed {
        Some(e) => Err(e),
        None => Ok(Mode::Replayed),
    }
}

/// The columns of a truth CSV used: per joint `ddq<j>`, `tau<j>`, `tau_ext<j>`, `q<j>`; `t`,
/// `fx`, `fy`.
struct TruthColumns {
    joints: Vec<[usize; 4]>,
    t: usize,
    fx: usize,
    fy: usize,
}

/// The used columns of the header `cols` for `n` joints; `bad` makes the error of a missing one.
fn truth_columns(
    cols: &[String],
    n: usize,
    bad: impl Fn(String) -> anyhow::Error,
) -> anyhow::Result<TruthColumns> {
    let col = |c: &str| -> anyhow::Result<usize> {
        cols.iter().position(|h| h == c).ok_or_else(|| {
            bad(format!("no column `{c}` (a vcan-sim --truth CSV has t,q1..,ddq1..,tau1..,tau_ext1..,fx,fy)"))
        })
    };
    let mut idx = Vec::new();
    for j in 1..=n {
        idx.push([
            col(&format!("ddq{j}"))?,
            col(&format!("tau{j}"))?,
            col(&format!("tau_ext{j}"))?,
            col(&format!("q{j}"))?,
        ]);
    }
    let t = col("t")?;
    let (fx, fy) = (col("fx")?, col("fy")?);
    Ok(TruthColumns {
        joints: idx,
        t,
        fx,
        fy,
    })
}

/// The numbers of a data line into `fields`, one per header column; else what is wrong.
fn parse_fields(line: &str, cols: &[String], fields: &mut Vec<f64>) -> Result<(), String> {
    fields.clear();
    for (k, f) in line.split(',').enumerate() {
        let v = f.trim().parse::<f64>().map_err(|_| {
            format!(
                "column `{}`: not a number: {f:?}",
                cols.get(k).map_or("?", |c| c.as_str())
            )
        })?;
        fields.push(v);
    }
    if fields.len() != cols.len() {
        return Err(format!(
            "{} fields, the header has {}",
            fields.len(),
            cols.len()
        ));
    }
    Ok(())
}

/// Read the `vcan-sim` truth CSV into `rec`: columns `ddq<j>`, `tau<j>`, `tau_ext<j>` for
/// joints 1..=n, `fx`, `fy` (others ignored); data row n is sample n. Returns the rows read.
pub fn read_truth(path: &Path, rec: &mut Recording) -> anyhow::Result<usize> {
    let name = path.display().to_string();
    let file =
        std::fs::File::open(path).map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?;
    let bad = |line: usize, what: String| -> anyhow::Error {
        ExitError::new(EXIT_BAD_INPUT, format!("{name}:{line}: {what}")).into()
    };
    let mut lines = BufReader::with_capacity(1 << 20, file).lines();
    let header = match lines.next() {
        Some(h) => h.map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?,
        None => return Err(bad(1, "empty file: not a vcan-sim truth CSV".into())),
    };
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let TruthColumns {
        joints: idx,
        t: t_col,
        fx,
        fy,
    } = truth_columns(&cols, rec.joints.len(), |what| bad(1, what))?;
    let period_s = rec.period_ns as f64 * 1e-9;
    let mut r = TruthRow::default();
    let mut n = 0;
    let mut fields: Vec<f64> = Vec::with_capacity(cols.len());
    let mut finite = vec![false; cols.len()];
    for (i, line) in lines.enumerate() {
        let line = line.map_err(|e| ExitError::new(EXIT_IO, format!("{name}: {e}")))?;
        let line_no = i + 2;
        if line.trim().is_empty() {
            continue;
        }
        parse_fields(&line, &cols, &mut fields).map_err(|what| bad(line_no, what))?;
        // Row n is sample n: its `t` is n sample periods (within half a period).
        let t = fields[t_col];
        if !((t - n as f64 * period_s).abs() <= 0.5 * period_s) {
            return Err(bad(
                line_no,
                format!(
                    "t = {t} s where data row {n} of a truth CSV is at {:.6} s (one row per sample period of {period_s} s from 0): the rows are not one per sample (a doubled, cut or resampled file?); give the `vcan-sim --truth` CSV of the run as written",
                    n as f64 * period_s
                ),
            ));
        }
        r.ddq.clear();
        r.tau.clear();
        r.tau_ext.clear();
        r.q.clear();
        for [a, t, e, q] in &idx {
            r.ddq.push(fields[*a]);
            r.tau.push(fields[*t]);
            r.tau_ext.push(fields[*e]);
            r.q.push(fields[*q]);
        }
        r.fx = fields[fx];
        r.fy = fields[fy];
        rec.set_truth_row(n as i64, &r);
        n += 1;
        for (k, v) in fields.iter().enumerate() {
            if v.is_finite() {
                finite[k] = true;
            }
        }
    }
    if n == 0 {
        return Err(bad(
            2,
            "no data rows (a header only): give the `vcan-sim --truth` CSV of the run".into(),
        ));
    }
    let mut used: Vec<usize> = idx.iter().flatten().copied().collect();
    used.extend([fx, fy]);
    if let Some(&k) = used.iter().find(|&&k| !finite[k]) {
        return Err(bad(
            1,
            format!(
                "column `{}` has no finite value in {n} rows: the truth cannot judge anything with it",
                cols[k]
            ),
        ));
    }
    Ok(n)
}
