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

use super::{config_error, ExitError, EXIT_BAD_INPUT, EXIT_IO, EXIT_OK, EXIT_USAGE};
use anyhow::Context;
use hodo_can::candump::{skipped_report, too_many_bad};
use hodo_core::Gateway;
use hodo_gateway::config::load_validated;
use hodo_gateway::runtime::replay::{
    replay_mapped, IfaceMap, ReplayError, ReplayOptions, ReplaySummary,
};
use std::io::{BufReader, BufWriter, IsTerminal, Read, Write};
use std::os::unix::fs::MetadataExt;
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

/// (device, inode) of a file's metadata.
pub(crate) fn identity(m: &std::fs::Metadata) -> (u64, u64) {
    (m.dev(), m.ino())
}

/// Where the output goes: the standard output, a non-regular file written in place, or a
/// regular file replaced at the end by the temporary file `tmp`.
enum Output {
    Stdout,
    InPlace(PathBuf),
    Replace { target: PathBuf, tmp: PathBuf },
}

impl Output {
    fn name(&self) -> String {
        match self {
            Output::Stdout => "<stdout>".into(),
            Output::InPlace(p) | Output::Replace { target: p, .. } => p.display().to_string(),
        }
    }
}

/// `/dev/stdout`, `/dev/stderr`, `/dev/fd/N`, `/proc/self/fd/N`: a descriptor of this process,
/// written in place even when it is a regular file (the shell's redirection owns that file).
fn names_own_descriptor(path: &Path) -> bool {
    path == Path::new("/dev/stdout")
        || path == Path::new("/dev/stderr")
        || path.starts_with("/dev/fd")
        || path.starts_with("/proc/self/fd")
}

/// Decide how to write `path`, refusing it when it is the input (`input_id`).
fn plan_output(
    path: &Path,
    input_id: Option<(u64, u64)>,
    input_name: &str,
) -> anyhow::Result<Output> {
    let same = |id: (u64, u64)| input_id == Some(id);
    let refuse = |out: &str| -> anyhow::Error {
        ExitError::new(EXIT_USAGE, format!("output {out} is the same file as the input {input_name}: refusing to overwrite the input")).into()
    };
    if path.as_os_str() == "-" {
        use std::os::fd::AsFd;
        let fd = std::io::stdout().as_fd().try_clone_to_owned();
        if let Ok(m) = fd.map(std::fs::File::from).and_then(|f| f.metadata()) {
            if m.is_file() && same(identity(&m)) {
                return Err(refuse("<stdout>"));
            }
        }
        return Ok(Output::Stdout);
    }
    match std::fs::metadata(path) {
        Ok(m) if same(identity(&m)) => Err(refuse(&path.display().to_string())),
        Ok(m) if !m.is_file() || names_own_descriptor(path) => {
            Ok(Output::InPlace(path.to_path_buf()))
        }
        _ => {
            // Through a symbolic link (dangling too), write the file it names, not the link.
            let target = std::fs::canonicalize(path).unwrap_or_else(|_| resolve_links(path));
            let file = target
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| "replay".into());
            let tmp = target.with_file_name(format!(".{file}.tmp-{}", std::process::id()));
            Ok(Output::Replace { target, tmp })
        }
    }
}

/// Where writing `path` puts a file that does not exist yet: its chain of symbolic links
/// followed to the end (also when the last one is dangling), with the directory made absolute.
fn resolve_links(path: &Path) -> PathBuf {
    let mut p = path.to_path_buf();
    // The kernel's limit on a chain of links (MAXSYMLINKS).
    for _ in 0..40 {
        let Ok(to) = std::fs::read_link(&p) else {
            break;
        };
        p = match p.parent() {
            Some(dir) if to.is_relative() => dir.join(to),
            _ => to,
        };
    }
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    dir.join(p.file_name().unwrap_or(p.as_os_str()))
}

/// The error of opening the output `out_name` (writing `file`, itself or its temporary
/// file): names the output and says what to do.
fn open_error(out_name: &str, file: &Path, tmp: bool, e: &std::io::Error) -> anyhow::Error {
    use std::io::ErrorKind as K;
    let dir = file
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let elsewhere = "write it elsewhere, or give -o - and redirect the standard output";
    let how = match e.kind() {
        K::PermissionDenied | K::ReadOnlyFilesystem if tmp => format!(
            ": the directory {} is not writable (the log is written beside its name, then renamed): {elsewhere}",
            dir.display()
        ),
        K::NotFound if !dir.is_dir() => {
            format!(": the directory {} does not exist", dir.display())
        }
        K::NotFound | K::PermissionDenied | K::ReadOnlyFilesystem => format!(
            ": no file can be created in {}: {elsewhere}",
            dir.display()
        ),
        K::IsADirectory => ": give the name of a file, not of a directory".to_string(),
        _ => String::new(),
    };
    let what = if tmp {
        format!(" (creating {})", file.display())
    } else {
        String::new()
    };
    ExitError::new(EXIT_IO, format!("cannot write {out_name}{what}: {e}{how}")).into()
}

/// Run the subcommand; returns the exit code.
pub fn run(args: Args) -> anyhow::Result<u8> {
    let v = load_validated(args.config.as_deref()).map_err(config_error)?;
    v.warn();
    let params = v.params.clone();
    let mut gw = Gateway::new(&params);
    let (origin, input, input_meta) = open_input(&args.input)?;
    let input_id = input_meta.as_ref().filter(|m| m.is_file()).map(identity);
    let size = input_meta
        .as_ref()
        .filter(|m| m.is_file())
        .map_or(0, |m| m.len());
    let output = plan_output(&args.output, input_id, &origin)?;
    let out_name = output.name();
    // From here a signal no longer kills the process: the output is put in order first.
    install_signal_handlers();
    let sink = open_sink(&output, &out_name)?;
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
        report_interrupted(&output, &out_name, &res);
        return Ok(EXIT_OK);
    }
    let res = res.and_then(|(sum, secs)| judge_input(&sum, &origin).map(|()| (sum, secs)));
    let (sum, secs) = finish_output(&output, res)?;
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

/// Open what `output` (named `out_name`) writes to: the standard output, the file in place,
/// or a new temporary file with the permissions of the file it replaces.
fn open_sink(output: &Output, out_name: &str) -> anyhow::Result<Box<dyn Write>> {
    Ok(match output {
        Output::Stdout => Box::new(std::io::stdout().lock()),
        Output::InPlace(p) => {
            Box::new(std::fs::File::create(p).map_err(|e| open_error(out_name, p, false, &e))?)
        }
        Output::Replace { target, tmp } => {
            let f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(tmp)
                .map_err(|e| open_error(out_name, tmp, true, &e))?;
            // A file that is replaced keeps its permissions.
            if let Ok(m) = std::fs::metadata(target) {
                let _ = f.set_permissions(m.permissions());
            }
            Box::new(f)
        }
    })
}

/// A replay stopped by a signal: the temporary file removed, and what the output holds said
/// on stderr.
fn report_interrupted(output: &Output, out_name: &str, res: &anyhow::Result<(ReplaySummary, f64)>) {
    let lines = res.as_ref().map_or(String::new(), |(sum, _)| {
        format!(" after {} input line(s)", sum.lines)
    });
    let what = match output {
        Output::Replace { target, tmp } => {
            let _ = std::fs::remove_file(tmp);
            format!(
                "{} not written (a file already there is left as it was)",
                target.display()
            )
        }
        _ => format!("{out_name} holds the frames up to there"),
    };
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

/// Put a replaced output in place: its temporary file renamed over the target after a replay
/// that succeeded, removed after one that failed.
fn finish_output<T>(output: &Output, res: anyhow::Result<T>) -> anyhow::Result<T> {
    match (output, res) {
        (Output::Replace { target, tmp }, Ok(sum)) => {
            std::fs::rename(tmp, target).map(|()| sum).map_err(|e| {
                let _ = std::fs::remove_file(tmp);
                anyhow::Error::new(e).context(format!(
                    "renaming {} to {}",
                    tmp.display(),
                    target.display()
                ))
            })
        }
        (Output::Replace { tmp, .. }, Err(e)) => {
            let _ = std::fs::remove_file(tmp);
            Err(e)
        }
        (_, r) => r,
    }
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
