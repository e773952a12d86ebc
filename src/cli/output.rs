//! Where a command's output goes (`replay -o`, `export -o`), decided before anything is
//! written.
//!
//! - `-` is the standard output.
//! - A file that is not a regular file (a device, a FIFO), and the names of this process's own
//!   descriptors (`/dev/stdout`, `/dev/stderr`, `/dev/fd/N`, `/proc/self/fd/N`: the shell's
//!   redirection owns that file), are written in place.
//! - A regular file (or a name not taken yet) is written to a temporary file beside it
//!   (`.NAME.tmp-PID`), renamed over it when the command succeeded and removed otherwise, so an
//!   interrupted or failed run never leaves a half-written file under the final name, and a file
//!   already there keeps its permissions. Through a symbolic link (a dangling one too) the file
//!   it names is written, not the link.
//! - An output that is one of the command's inputs (the same device and inode: the same path, a
//!   hard link or a symbolic link) is refused, exit 2.

use super::{ExitError, EXIT_IO, EXIT_USAGE};
use std::os::unix::fs::MetadataExt;
// Where writing a path puts a file that does not exist yet (its links followed, also a
// dangling one): the simulator's outputs are planned by the same rule.
use std::path::{Path, PathBuf};
use vcan_sim::cli::output::resolve_links;

/// (device, inode) of a file's metadata.
pub(crate) fn identity(m: &std::fs::Metadata) -> (u64, u64) {
    (m.dev(), m.ino())
}

/// An input the output must not be: its name in messages and its (device, inode).
pub(crate) struct Input {
    pub name: String,
    pub id: (u64, u64),
}

impl Input {
    /// The input at `path` when it is a regular file (`-` and unreadable paths are none).
    #[cfg_attr(not(feature = "export"), allow(dead_code))]
    pub(crate) fn of_path(path: &Path) -> Option<Self> {
        if path.as_os_str() == "-" {
            return None;
        }
        let m = std::fs::metadata(path).ok().filter(|m| m.is_file())?;
        Some(Self {
            name: path.display().to_string(),
            id: identity(&m),
        })
    }
}

/// How the output is written (module doc).
pub(crate) enum Output {
    Stdout,
    InPlace(PathBuf),
    Replace { target: PathBuf, tmp: PathBuf },
}

/// `/dev/stdout`, `/dev/stderr`, `/dev/fd/N`, `/proc/self/fd/N`: a descriptor of this process.
fn names_own_descriptor(path: &Path) -> bool {
    path == Path::new("/dev/stdout")
        || path == Path::new("/dev/stderr")
        || path.starts_with("/dev/fd")
        || path.starts_with("/proc/self/fd")
}

impl Output {
    /// Decide how to write `path`, refusing it when it is one of `inputs`. `command` names the
    /// temporary file's fallback when `path` has no file name.
    pub(crate) fn plan(path: &Path, inputs: &[Input], command: &str) -> anyhow::Result<Self> {
        let same = |id: (u64, u64)| inputs.iter().find(|i| i.id == id);
        let refuse = |out: &str, input: &Input| -> anyhow::Error {
            ExitError::new(
                EXIT_USAGE,
                format!(
                    "output {out} is the same file as the input {}: refusing to overwrite the input",
                    input.name
                ),
            )
            .into()
        };
        if path.as_os_str() == "-" {
            use std::os::fd::AsFd;
            let fd = std::io::stdout().as_fd().try_clone_to_owned();
            if let Ok(m) = fd.map(std::fs::File::from).and_then(|f| f.metadata()) {
                if let Some(input) = same(identity(&m)).filter(|_| m.is_file()) {
                    return Err(refuse("<stdout>", input));
                }
            }
            return Ok(Output::Stdout);
        }
        if let Ok(m) = std::fs::metadata(path) {
            if let Some(input) = same(identity(&m)) {
                return Err(refuse(&path.display().to_string(), input));
            }
            if !m.is_file() || names_own_descriptor(path) {
                return Ok(Output::InPlace(path.to_path_buf()));
            }
        }
        let target = std::fs::canonicalize(path).unwrap_or_else(|_| resolve_links(path));
        let file = target
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| command.into());
        let tmp = target.with_file_name(format!(".{file}.tmp-{}", std::process::id()));
        Ok(Output::Replace { target, tmp })
    }

    /// The output's name in messages.
    pub(crate) fn name(&self) -> String {
        match self {
            Output::Stdout => "<stdout>".into(),
            Output::InPlace(p) | Output::Replace { target: p, .. } => p.display().to_string(),
        }
    }

    /// Open the file to write: the file itself in place, or a new temporary file with the
    /// permissions of the file it replaces; `None` for the standard output.
    pub(crate) fn open(&self) -> anyhow::Result<Option<std::fs::File>> {
        let name = self.name();
        match self {
            Output::Stdout => Ok(None),
            Output::InPlace(p) => std::fs::File::create(p)
                .map(Some)
                .map_err(|e| open_error(&name, p, false, &e)),
            Output::Replace { target, tmp } => {
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .open(tmp)
                    .map_err(|e| open_error(&name, tmp, true, &e))?;
                if let Ok(m) = std::fs::metadata(target) {
                    let _ = f.set_permissions(m.permissions());
                }
                Ok(Some(f))
            }
        }
    }

    /// Put the output in place after the command: its temporary file renamed over the target
    /// when `res` is a success, removed when it is an error.
    pub(crate) fn finish<T>(&self, res: anyhow::Result<T>) -> anyhow::Result<T> {
        match (self, res) {
            (Output::Replace { target, tmp }, Ok(v)) => {
                std::fs::rename(tmp, target).map(|()| v).map_err(|e| {
                    let _ = std::fs::remove_file(tmp);
                    ExitError::new(
                        EXIT_IO,
                        format!("renaming {} to {}: {e}", tmp.display(), target.display()),
                    )
                    .into()
                })
            }
            (Output::Replace { tmp, .. }, Err(e)) => {
                let _ = std::fs::remove_file(tmp);
                Err(e)
            }
            (_, r) => r,
        }
    }

    /// After an interruption: the temporary file removed; what the output holds, for the
    /// message.
    pub(crate) fn abandon(&self, done: &str) -> String {
        match self {
            Output::Replace { target, tmp } => {
                let _ = std::fs::remove_file(tmp);
                format!(
                    "{} not written (a file already there is left as it was)",
                    target.display()
                )
            }
            _ => format!("{} holds {done}", self.name()),
        }
    }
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
            ": the directory {} is not writable (the output is written beside its name, then renamed): {elsewhere}",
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
