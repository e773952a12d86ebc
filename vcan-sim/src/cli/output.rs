//! The output files of `vcan-sim` (`--log`, `--truth`): where each goes, the refusal of one file
//! named twice, and the replacement of a regular file at the end.
//!
//! - `-` is the standard output (only one of the two outputs can be it).
//! - The two outputs must be different files: the same path, a hard or symbolic link to the
//!   same file (same device and inode), a symbolic link to where the other one will be (a
//!   dangling link, [`resolve_links`]), or `-` with the other one being the file the standard
//!   output is redirected to, is refused (exit 2) before anything is opened for writing.
//! - A regular file is written to a temporary file beside it (`.NAME.tmp-PID`) that is renamed
//!   over it once everything is written, so a failed or interrupted run never leaves a
//!   half-written log under the final name (the replaced file keeps its permissions). Through
//!   a symbolic link, dangling or not, the file it names is written, and the link stays. Other
//!   outputs (`-`, `/dev/stdout` and the other names of this process's descriptors, a device,
//!   a FIFO) are written in place.
//! - Errors name the output (`writing log out.log: …`, `writing standard output: …`) and keep
//!   the `io::Error`: `main` ends quietly (exit 0) when the reader of a pipe went away, and
//!   exits 4 on any other write error (a full disk).

use super::{Failure, EXIT_IO, EXIT_USAGE};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// (device, inode) of a file's metadata.
fn identity(m: &std::fs::Metadata) -> (u64, u64) {
    (m.dev(), m.ino())
}

/// `/dev/stdout`, `/dev/stderr`, `/dev/fd/N`, `/proc/self/fd/N`: a descriptor of this process,
/// written in place even when it is a regular file (the shell's redirection owns that file).
fn names_own_descriptor(path: &Path) -> bool {
    path == Path::new("/dev/stdout")
        || path == Path::new("/dev/stderr")
        || path.starts_with("/dev/fd")
        || path.starts_with("/proc/self/fd")
}

/// The identity of the standard output, when it is a file (not a terminal or pipe we cannot
/// name).
fn stdout_identity() -> Option<(u64, u64)> {
    use std::os::fd::AsFd;
    let fd = io::stdout().as_fd().try_clone_to_owned().ok()?;
    std::fs::File::from(fd)
        .metadata()
        .ok()
        .map(|m| identity(&m))
}

/// What an output name denotes, for comparing two outputs before either is opened.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Key {
    /// An existing file (device, inode).
    File(u64, u64),
    /// A file not there yet: its absolute path (the directory resolved through links).
    New(PathBuf),
    /// The standard output when it is not a file (terminal, pipe).
    Stdout,
}

fn key(path: &Path) -> Key {
    if path.as_os_str() == "-" {
        return stdout_identity().map_or(Key::Stdout, |(d, i)| Key::File(d, i));
    }
    match std::fs::metadata(path) {
        Ok(m) => Key::File(m.dev(), m.ino()),
        Err(_) => Key::New(resolve_links(path)),
    }
}

/// Most symbolic links followed in a chain (the kernel's limit, `MAXSYMLINKS`).
const MAX_LINKS: usize = 40;

/// Where writing `path` puts a file that does not exist yet: `path`'s chain of symbolic links
/// followed to its end (also when the last one is dangling), its directory made absolute with
/// the links in it resolved. So `L -> x.log` and `./x.log` give the same path before either
/// exists.
pub fn resolve_links(path: &Path) -> PathBuf {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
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

/// Refuse a log and a truth CSV that are the same file (exit 2).
pub fn check_distinct(log: Option<&Path>, truth: Option<&Path>) -> Result<(), Failure> {
    let (Some(log), Some(truth)) = (log, truth) else {
        return Ok(());
    };
    if key(log) == key(truth) {
        return Err(Failure::new(
            EXIT_USAGE,
            anyhow::anyhow!(
                "--log {} and --truth {} are the same file: give two different files",
                log.display(),
                truth.display()
            ),
        ));
    }
    Ok(())
}

/// How an output is written.
#[derive(Debug)]
enum Target {
    Stdout,
    InPlace(PathBuf),
    Replace { target: PathBuf, tmp: PathBuf },
}

/// An output being written; [`OutFile::finish`] flushes it and puts it under its name. Dropped
/// without `finish` (an error), its temporary file is removed.
pub struct OutFile {
    /// What it is (`log`, `truth CSV`), for messages.
    what: &'static str,
    place: Target,
    /// `None` once finished.
    writer: Option<BufWriter<Box<dyn Write>>>,
}

impl std::fmt::Debug for OutFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OutFile")
            .field("what", &self.what)
            .field("place", &self.place)
            .finish_non_exhaustive()
    }
}

impl OutFile {
    /// Open the output `path` (`what` names it in messages).
    pub fn create(path: &Path, what: &'static str) -> Result<Self, Failure> {
        // Names the output (and the temporary file beside it, when that is what failed) and
        // says what to do.
        let open_fail = |p: &Path, e: io::Error| {
            use io::ErrorKind as K;
            let dir = p
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            let elsewhere = "write it elsewhere, or give - and redirect the standard output";
            let how = match e.kind() {
                K::NotFound if !dir.is_dir() => {
                    format!("the directory {} does not exist", dir.display())
                }
                K::NotFound | K::PermissionDenied | K::ReadOnlyFilesystem => format!(
                    "no file can be created in {} (the output is written beside its name, then renamed): {elsewhere}",
                    dir.display()
                ),
                _ => String::new(),
            };
            let beside = if p == path {
                String::new()
            } else {
                format!(" (creating {})", p.display())
            };
            let mut msg = format!("cannot write {what} {}{beside}", path.display());
            if !how.is_empty() {
                msg = format!("{msg}: {e}: {how}");
                return Failure::new(EXIT_IO, anyhow::anyhow!(msg));
            }
            Failure::new(EXIT_IO, anyhow::Error::new(e).context(msg))
        };
        let (place, sink): (Target, Box<dyn Write>) = if path.as_os_str() == "-" {
            (Target::Stdout, Box::new(io::stdout()))
        } else {
            match std::fs::metadata(path) {
                Ok(m) if !m.is_file() || names_own_descriptor(path) => {
                    let f = std::fs::OpenOptions::new()
                        .write(true)
                        .truncate(true)
                        .open(path)
                        .map_err(|e| open_fail(path, e))?;
                    (Target::InPlace(path.to_path_buf()), Box::new(f))
                }
                old => {
                    // Through a symbolic link (dangling too), write the file it names, not the
                    // link.
                    let target =
                        std::fs::canonicalize(path).unwrap_or_else(|_| resolve_links(path));
                    let file = target
                        .file_name()
                        .map(|f| f.to_string_lossy().into_owned())
                        .unwrap_or_else(|| "vcan-sim".into());
                    let tmp = target.with_file_name(format!(".{file}.tmp-{}", std::process::id()));
                    let f = std::fs::OpenOptions::new()
                        .write(true)
                        .create_new(true)
                        .open(&tmp)
                        .map_err(|e| open_fail(&tmp, e))?;
                    if let Ok(m) = old {
                        let _ = f.set_permissions(m.permissions());
                    }
                    (Target::Replace { target, tmp }, Box::new(f))
                }
            }
        };
        Ok(Self {
            what,
            place,
            writer: Some(BufWriter::with_capacity(1 << 16, sink)),
        })
    }

    /// The name in messages: `standard output` or `log out.log`.
    fn name(&self) -> String {
        match &self.place {
            Target::Stdout => "standard output".into(),
            Target::InPlace(p) | Target::Replace { target: p, .. } => {
                format!("{} {}", self.what, p.display())
            }
        }
    }

    /// The error `e` of writing this output, naming it and keeping its kind.
    fn label(&self, e: io::Error) -> io::Error {
        io::Error::new(e.kind(), format!("writing {}: {e}", self.name()))
    }

    /// A failure of writing this output (exit 4; BrokenPipe is ended quietly by `main`).
    pub fn failure(&self, e: io::Error) -> Failure {
        Failure::new(EXIT_IO, self.label(e))
    }

    /// After SIGINT or SIGTERM stopped an offline run: a file that would be replaced is not
    /// (its temporary file is removed, a file already under its name is left as it was); an
    /// output written in place (`-`, a FIFO, a device) is flushed, ending with the last whole
    /// sample. Says which, for the closing message.
    pub fn interrupt(mut self) -> String {
        match &self.place {
            Target::Replace { target, .. } => {
                let what = format!(
                    "{} {} not written (a file already there is left as it was)",
                    self.what,
                    target.display()
                );
                // `Drop` removes the temporary file.
                drop(self);
                what
            }
            Target::Stdout | Target::InPlace(_) => {
                let name = self.name();
                // A reader that went away or a full device: nothing more to do on the way out.
                let _ = self.writer.take().map(|mut w| w.flush());
                self.place = Target::Stdout;
                format!("{name} ends with the last sample simulated")
            }
        }
    }

    /// Flush and, for a replaced file, rename it over its target.
    pub fn finish(mut self) -> Result<(), Failure> {
        if let Some(mut w) = self.writer.take() {
            w.flush().map_err(|e| self.failure(e))?;
            drop(w);
        }
        if let Target::Replace { target, tmp } = &self.place {
            std::fs::rename(tmp, target).map_err(|e| {
                let _ = std::fs::remove_file(tmp);
                Failure::new(
                    EXIT_IO,
                    anyhow::Error::new(e).context(format!(
                        "renaming {} to {}",
                        tmp.display(),
                        target.display()
                    )),
                )
            })?;
        }
        self.place = Target::Stdout;
        Ok(())
    }
}

impl Write for OutFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.writer.as_mut() {
            Some(w) => match w.write(buf) {
                Ok(n) => Ok(n),
                Err(e) => Err(self.label(e)),
            },
            None => Err(io::Error::other("output already finished")),
        }
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => match w.write_all(buf) {
                Ok(()) => Ok(()),
                Err(e) => Err(self.label(e)),
            },
            None => Err(io::Error::other("output already finished")),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => match w.flush() {
                Ok(()) => Ok(()),
                Err(e) => Err(self.label(e)),
            },
            None => Ok(()),
        }
    }
}

impl Drop for OutFile {
    fn drop(&mut self) {
        if let Target::Replace { tmp, .. } = &self.place {
            // Unfinished: what was written must not stay behind.
            drop(self.writer.take());
            let _ = std::fs::remove_file(tmp);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vcan-sim-out-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_same_file_twice_is_refused_through_links_and_new_paths() {
        let d = dir("same");
        let a = d.join("a.log");
        assert!(check_distinct(Some(&a), Some(&d.join("./a.log"))).is_err());
        assert!(check_distinct(Some(&a), Some(&d.join("b.csv"))).is_ok());
        std::fs::write(&a, "x").unwrap();
        std::fs::hard_link(&a, d.join("hard")).unwrap();
        std::os::unix::fs::symlink(&a, d.join("soft")).unwrap();
        for other in ["a.log", "hard", "soft"] {
            let e = check_distinct(Some(&a), Some(&d.join(other))).unwrap_err();
            assert_eq!(e.code, EXIT_USAGE, "{other}");
        }
        assert_eq!(std::fs::read(&a).unwrap(), b"x");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_file_appears_under_its_name_only_when_finished() {
        let d = dir("replace");
        let a = d.join("a.log");
        std::fs::write(&a, "old").unwrap();
        let mut f = OutFile::create(&a, "log").unwrap();
        f.write_all(b"new").unwrap();
        f.flush().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"old");
        f.finish().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        let mut f = OutFile::create(&a, "log").unwrap();
        f.write_all(b"half").unwrap();
        drop(f); // an error path: nothing replaced, no temporary file left
        assert_eq!(std::fs::read(&a).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
