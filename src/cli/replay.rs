//! `hodo-gateway replay IN.log -o OUT.log [--config FILE] [--all]`: the gateway core over a
//! log (candump, Vector ASC/BLF, PEAK TRC: docs/logs.md); output frames written as a candump
//! log (byte-identical to the live path's).
//!
//! `-` is the standard input (for `IN.log`) or output (for `-o`). An output that is the same
//! file as the input (same device and inode: the same path, a hard link or a symbolic link) is
//! refused before anything is opened for writing (exit 2). A regular output file is written to
//! a temporary file beside it (`.NAME.tmp-PID`) that is renamed over it at the end, so an
//! interrupted or failed replay never leaves a half-written log under the final name; other
//! outputs (`-`, `/dev/stdout` and the other names of this process's descriptors, a device, a
//! FIFO) are written in place.
//!
//! SIGINT or SIGTERM stops the replay before its next input frame, also while it waits for
//! input or for a reader of its output ([`Interruptible`]), and it exits 0: a regular output
//! file is then not written (the temporary file is removed, a file already under the name is
//! left as it was); an output written in place holds the frames up to there.

use super::output::{identity, Input, Output};
use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK};
use anyhow::Context;
use hodo_can::candump::{skipped_report, too_many_bad};
use hodo_core::Gateway;
use hodo_gateway::config::load_validated;
use hodo_gateway::runtime::replay::{
    replay_mapped, IfaceMap, ReplayError, ReplayOptions, ReplaySummary,
};
use std::io::{BufReader, BufWriter, IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU64, Ordering};
use std::sync::Arc;

/// Set by SIGINT or SIGTERM once [`install_signal_handlers`] ran.
static STOP: AtomicBool = AtomicBool::new(false);
/// The signal that set [`STOP`].
static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::Relaxed);
    STOP.store(true, Ordering::Relaxed);
}

/// SIGINT and SIGTERM set [`STOP`] instead of ending the process, without `SA_RESTART`: a
/// read or write that waits (a pipe) returns `EINTR`, which [`Interruptible`] turns into the
/// end of the replay.
fn install_signal_handlers() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `sigaction` is called with a zeroed, then filled `struct sigaction` that
        // outlives the call; the handler only stores to atomics, which is async-signal-safe.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0;
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// The name of the signal that stopped the replay.
fn signal_name() -> &'static str {
    match SIGNAL.load(Ordering::Relaxed) {
        libc::SIGTERM => "SIGTERM",
        _ => "SIGINT",
    }
}

/// The replay's input and output once a signal can stop it. Once [`STOP`] is set, a read
/// ends the input (0 bytes), and a write that was waiting (`EINTR`: a pipe whose reader does
/// not read) fails; a write that can go on goes on, so that what is flushed ends with a whole
/// line. An `EINTR` without [`STOP`] is retried.
struct Interruptible<T>(T);

/// The error of a write that a signal ended (not `Interrupted`, which writers retry).
fn stopped() -> std::io::Error {
    std::io::Error::other("stopped by a signal (SIGINT or SIGTERM)")
}

impl<R: Read> Read for Interruptible<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            if STOP.load(Ordering::Relaxed) {
                return Ok(0);
            }
            match self.0.read(buf) {
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                r => return r,
            }
        }
    }
}

impl<W: Write> Write for Interruptible<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        loop {
            match self.0.write(buf) {
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {
                    if STOP.load(Ordering::Relaxed) {
                        return Err(stopped());
                    }
                }
                r => return r,
            }
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

/// Arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input log: candump (`candump -l`), Vector ASC or BLF, PEAK TRC, told apart by content
    /// (docs/logs.md); `-` = standard input.
    pub input: PathBuf,
    /// Output candump log of the gateway's frames (`-` = standard output).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Gateway config (TOML); the embedded default when omitted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also copy the input frames to the output.
    #[arg(long)]
    pub all: bool,
    /// Skip malformed log lines instead of failing: their count and the first 5 (number and
    /// reason) go to stderr. Still exit 3 (and leave no output file) when more than half the
    /// lines are malformed or no line holds a frame.
    #[arg(long)]
    pub skip_bad: bool,
}

/// A reader that counts the bytes it has read (for the progress bars of replay and report).
pub(crate) struct Counting<R> {
    pub(crate) inner: R,
    pub(crate) bytes: Arc<AtomicU64>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.bytes.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let v = load_validated(args.config.as_deref()).map_err(config_error)?;
    v.warn();
    let params = v.params.clone();
    let mut gw = Gateway::new(&params);
    let (origin, input, input_meta) = open_input(&args.input)?;
    let inputs: Vec<Input> = input_meta
        .as_ref()
        .filter(|m| m.is_file())
        .map(|m| Input {
            name: origin.clone(),
            id: identity(m),
        })
        .into_iter()
        .collect();
    let size = input_meta
        .as_ref()
        .filter(|m| m.is_file())
        .map_or(0, |m| m.len());
    let output = Output::plan(&args.output, &inputs, "replay")?;
    let out_name = output.name();
    // From here a signal no longer kills the process: the output is put in order first.
    install_signal_handlers();
    let sink = open_sink(&output)?;
    let res = write_replay(
        &mut gw,
        input,
        size,
        &origin,
        sink,
        &out_name,
        (
            ReplayOptions {
                all: args.all,
                skip_bad: args.skip_bad,
            },
            IfaceMap::new(v.sensors_iface, v.gateway_iface),
        ),
    );
    if STOP.load(Ordering::Relaxed) {
        report_interrupted(&output, &res);
        return Ok(EXIT_OK);
    }
    let res = res.and_then(|(sum, secs)| judge_input(&sum, &origin).map(|()| (sum, secs)));
    let (sum, secs) = output.finish(res)?;
    print_summary(&sum, secs, &origin, v.cycle.max_silence_ms);
    eprintln!("replay: {}", gw.stats());
    eprintln!("replay: cycle latency {}", gw.latency());
    Ok(EXIT_OK)
}

/// The input at `path` (`-`: the standard input): its name in messages, the reader, and its
/// metadata when known.
fn open_input(path: &Path) -> anyhow::Result<(String, Box<dyn Read>, Option<std::fs::Metadata>)> {
    if path.as_os_str() == "-" {
        use std::os::fd::AsFd;
        let meta = std::io::stdin()
            .as_fd()
            .try_clone_to_owned()
            .map(std::fs::File::from)
            .and_then(|f| f.metadata())
            .ok();
        return Ok((
            "<stdin>".to_string(),
            Box::new(std::io::stdin().lock()),
            meta,
        ));
    }
    let origin = path.display().to_string();
    let file =
        std::fs::File::open(path).map_err(|e| ExitError::new(EXIT_IO, format!("{origin}: {e}")))?;
    let meta = file.metadata().ok();
    Ok((origin, Box::new(file), meta))
}

/// Open what `output` writes to: the standard output, the file in place, or a new temporary
/// file ([`Output::open`]).
fn open_sink(output: &Output) -> anyhow::Result<Box<dyn Write>> {
    Ok(match output.open()? {
        Some(f) => Box::new(f),
        None => Box::new(std::io::stdout().lock()),
    })
}

/// A replay stopped by a signal: the temporary file removed, and what the output holds said
/// on stderr.
fn report_interrupted(output: &Output, res: &anyhow::Result<(ReplaySummary, f64)>) {
    let lines = res.as_ref().map_or(String::new(), |(sum, _)| {
        format!(" after {} input line(s)", sum.lines)
    });
    let what = output.abandon("the frames up to there");
    eprintln!("replay: interrupted by {}{lines}: {what}", signal_name());
}

/// The input `origin` judged from its summary: the `--skip-bad` report, exit 3 when too many
/// of its lines are malformed, a warning when it holds no frame.
fn judge_input(sum: &ReplaySummary, origin: &str) -> anyhow::Result<()> {
    if sum.skipped > 0 {
        eprintln!(
            "{}",
            skipped_report("replay: ", origin, sum.skipped, sum.lines, &sum.first_bad)
        );
    }
    if too_many_bad(sum.skipped, sum.lines, sum.frames_in) {
        return Err(anyhow::Error::new(ExitError::new(
            EXIT_BAD_INPUT,
            format!(
                "{origin}: {} of {} lines malformed{}: not a candump log?",
                sum.skipped,
                sum.lines,
                if sum.frames_in == 0 { ", no frame" } else { "" }
            ),
        )));
    }
    if sum.frames_in == 0 {
        eprintln!(
            "replay: warning: {origin}: no frames in the log ({} line(s))",
            sum.lines
        );
    }
    Ok(())
}

/// The summary of a finished replay of `origin` on stderr: the frame counts and rate, then
/// the warnings on its interfaces, silences (longer than `max_silence_ms`) and backward
/// times.
fn print_summary(sum: &ReplaySummary, secs: f64, origin: &str, max_silence_ms: u64) {
    eprintln!(
        "replay: {} input frames -> {} output frames in {secs:.2} s ({:.2} M frames/s){}",
        sum.frames_in,
        sum.frames_out,
        sum.frames_in as f64 / secs.max(1e-9) / 1e6,
        if sum.skipped > 0 {
            format!(", {} malformed lines skipped", sum.skipped)
        } else {
            String::new()
        }
    );
    if let Some(w) = sum
        .ifaces
        .as_ref()
        .and_then(|m| m.warning("replay: ", origin))
    {
        eprintln!("{w}");
    }
    if let Some((line, gap_ns)) = sum.first_silence {
        eprintln!(
            "replay: warning: {origin}:{line}: time jumps by {:.6} s, more than cycle.max_silence_ms = {max_silence_ms} ms: session ended (one stale status), resumed at the new time{}",
            gap_ns as f64 * 1e-9,
            if sum.silences > 1 { format!(" ({} such silences in all)", sum.silences) } else { String::new() }
        );
    }
    if let Some((line, by_ns)) = sum.first_backward {
        eprintln!(
            "replay: warning: {origin}:{line}: time goes backward by {:.6} s ({} line(s) earlier than a line before them)",
            by_ns as f64 * 1e-9,
            sum.backward
        );
    }
}

/// The progress of a replay that has read `read` of `size` input bytes, in percent: 0 when the
/// size is unknown (standard input, a pipe), at most 99 until the replay ends.
fn progress_percent(read: u64, size: u64) -> u64 {
    if size == 0 {
        return 0;
    }
    (u128::from(read) * 100 / u128::from(size)).min(99) as u64
}

/// The replay itself, from `input` (`size` bytes, 0 when unknown) to `sink`, with the options
/// and the interface rule; returns the summary and the seconds it took. Write errors keep their `io::Error` (a closed pipe ends quietly).
fn write_replay(
    gw: &mut Gateway<hodo_core::PipelineEstimator>,
    input: Box<dyn Read>,
    size: u64,
    origin: &str,
    sink: Box<dyn Write>,
    out_name: &str,
    (opts, ifaces): (ReplayOptions, IfaceMap),
) -> anyhow::Result<(ReplaySummary, f64)> {
    let mut out = BufWriter::with_capacity(1 << 20, Interruptible(sink));
    let bytes = Arc::new(AtomicU64::new(0));
    let input = BufReader::with_capacity(
        1 << 20,
        Counting {
            inner: Interruptible(input),
            bytes: Arc::clone(&bytes),
        },
    );
    let tty = std::io::stderr().is_terminal();
    let start = std::time::Instant::now();
    // The share of the input bytes read so far (read ahead by at most the 1 MiB buffer).
    let progress = |n: u64| {
        if tty {
            let pct = progress_percent(bytes.load(Ordering::Relaxed), size);
            let bar = "#".repeat((pct / 5) as usize);
            eprint!(
                "\rreplay [{bar:<20}] {pct:>2}% {n} frames {:.1} s",
                start.elapsed().as_secs_f64()
            );
        }
    };
    let res = replay_mapped(
        gw,
        input,
        origin,
        &mut out,
        (opts, Some(ifaces), &STOP),
        progress,
    );
    if tty {
        eprintln!();
    }
    let sum = match res {
        Ok(s) => s,
        Err(e @ ReplayError::Read { .. }) => return Err(read_failed(&e).into()),
        Err(ReplayError::Write(e)) => {
            return Err(anyhow::Error::new(e).context(format!("writing {out_name}")))
        }
    };
    out.flush().with_context(|| format!("writing {out_name}"))?;
    Ok((sum, start.elapsed().as_secs_f64()))
}

/// The exit of a log that could not be read: an I/O error (exit 4) or a malformed log (exit 3).
pub(crate) fn read_failed(e: &ReplayError) -> ExitError {
    let io = matches!(
        e,
        ReplayError::Read {
            source: hodo_can::candump::ReadError::Io(_),
            ..
        }
    );
    ExitError::new(if io { EXIT_IO } else { EXIT_BAD_INPUT }, e.to_string())
}

#[cfg(test)]
mod tests {
    use super::progress_percent;

    #[test]
    fn progress_is_the_share_of_the_bytes_read() {
        // Whatever the line length: a log of 30-byte lines half read is at 50 %.
        assert_eq!(progress_percent(15 * 1000, 30 * 1000), 50);
        assert_eq!(progress_percent(0, 1000), 0);
        assert_eq!(
            progress_percent(1000, 1000),
            99,
            "100 % only when the replay is done"
        );
        assert_eq!(progress_percent(5, 0), 0, "unknown size");
        assert_eq!(progress_percent(u64::MAX, u64::MAX), 99, "no overflow");
    }

    #[test]
    fn counting_reader_counts_the_bytes_read() {
        use std::io::Read;
        let bytes = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let mut r = super::Counting {
            inner: &b"0123456789"[..],
            bytes: std::sync::Arc::clone(&bytes),
        };
        let mut buf = [0u8; 4];
        assert_eq!(r.read(&mut buf).ok(), Some(4));
        let mut rest = Vec::new();
        assert_eq!(r.read_to_end(&mut rest).ok(), Some(6));
        assert_eq!(bytes.load(std::sync::atomic::Ordering::Relaxed), 10);
    }
}
