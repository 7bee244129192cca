//! The one writer of files: every file mirror writes (`mirror generate -o`, the CSV and SVG
//! outputs, `mirror paper`'s figures, the build.rs [`Builder`](crate::Builder)'s module)
//! goes through [`write_atomic`].
//!
//! What it does with the target path:
//!
//! - **a regular file, or nothing yet**: the data goes into a new temporary file in the
//!   target's folder, created exclusively (`O_EXCL`) under a random name `.mirror-XXXXXX.tmp`
//!   (so a planted file or link at a guessable name is never followed), flushed and synced,
//!   then renamed over the target. A failure, or SIGINT, SIGTERM, SIGHUP, SIGQUIT or SIGXFSZ
//!   (the file-size limit) during the write (held until it is done), leaves the old file as it was and no temporary file;
//!   only SIGKILL or a crash can leave a `.mirror-*.tmp` behind. A replaced file keeps its
//!   permission bits; a new one gets `0o666` less the umask.
//! - **a symbolic link**: the file it points at (through any chain of links, dangling or not)
//!   is written as above; the link itself stays.
//! - **a FIFO, a character device (`/dev/null`, a terminal) or the process's own standard
//!   output** (`/dev/stdout`, `/dev/fd/1`, also when that is a regular file): written
//!   through, in place, never replaced.
//! - **a directory, a block device, a socket**, or **one of the run's inputs** (the same
//!   file by device and inode, whatever path names it): refused, nothing written
//!   ([`WriteError::Refused`]).

use std::fmt;
use std::fs;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};

/// Why [`write_atomic`] wrote nothing (or, for a write-through target, not everything).
#[derive(Debug)]
pub enum WriteError {
    /// The target may not be written: a directory, a block device or socket, or an input.
    Refused {
        /// The target as the caller named it.
        path: PathBuf,
        /// Why, as a phrase (`is a directory`, …).
        reason: String,
    },
    /// An I/O error; a replaced target keeps its old content.
    Io {
        /// The target as the caller named it.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
}

impl fmt::Display for WriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WriteError::Refused { path, reason } => {
                write!(f, "{}: error: {reason}", path.display())
            }
            WriteError::Io { path, source } => {
                write!(f, "{}: error: cannot write: {source}", path.display())
            }
        }
    }
}

impl std::error::Error for WriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            WriteError::Io { source, .. } => Some(source),
            WriteError::Refused { .. } => None,
        }
    }
}

/// Writes `data` to `path` (see the module docs for what happens with each kind of target),
/// refusing to write over any of `inputs`, the files the run has read.
pub fn write_atomic(path: &Path, data: &[u8], inputs: &[&Path]) -> Result<(), WriteError> {
    let io_err = |source: io::Error| WriteError::Io {
        path: path.to_path_buf(),
        source,
    };
    let refuse = |reason: String| WriteError::Refused {
        path: path.to_path_buf(),
        reason,
    };
    let meta = match fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            // Nothing there, or a dangling link: create the file the link chain ends at.
            let target = resolve_links(path).map_err(io_err)?;
            return replace(&target, data, None).map_err(io_err);
        }
        Err(e) => return Err(io_err(e)),
    };
    if meta.is_dir() {
        return Err(refuse("is a directory, not a file".into()));
    }
    for input in inputs {
        if fs::metadata(input).is_ok_and(|m| same_file(&meta, &m, path, input)) {
            return Err(refuse(format!(
                "is the input {}; refusing to overwrite it (choose another output file)",
                input.display()
            )));
        }
    }
    if is_stdout(&meta) {
        let mut out = io::stdout().lock();
        return out
            .write_all(data)
            .and_then(|()| out.flush())
            .map_err(io_err);
    }
    if is_stream(&meta) {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io_err)?;
        return f.write_all(data).and_then(|()| f.flush()).map_err(io_err);
    }
    if !meta.is_file() {
        return Err(refuse(format!(
            "is not a regular file ({}); refusing to replace it",
            kind_name(&meta)
        )));
    }
    let target = fs::canonicalize(path).map_err(io_err)?;
    replace(&target, data, Some(meta.permissions())).map_err(io_err)
}

/// The path a chain of symbolic links at `path` ends at (`path` itself if it is no link).
fn resolve_links(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// Writes `data` to a fresh temporary file next to `target` and renames it over `target`.
fn replace(target: &Path, data: &[u8], perms: Option<fs::Permissions>) -> io::Result<()> {
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    // Declared first, so dropped last: the temporary file is renamed or removed before a
    // held signal ends the process.
    let _held = signals::hold();
    let mut b = tempfile::Builder::new();
    b.prefix(".mirror-").suffix(".tmp");
    #[cfg(unix)]
    if perms.is_none() {
        use std::os::unix::fs::PermissionsExt as _;
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    let mut tmp = b.tempfile_in(dir)?;
    tmp.write_all(data)?;
    tmp.flush()?;
    if let Some(p) = perms {
        tmp.as_file().set_permissions(p)?;
    }
    tmp.as_file().sync_all()?;
    tmp.persist(target).map_err(|e| e.error)?;
    // Make the rename itself durable (best effort: not every system syncs folders).
    #[cfg(unix)]
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Whether `a` (at `pa`) and `b` (at `pb`) are the same file.
fn same_file(a: &fs::Metadata, b: &fs::Metadata, pa: &Path, pb: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        let _ = (pa, pb);
        a.dev() == b.dev() && a.ino() == b.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        matches!((fs::canonicalize(pa), fs::canonicalize(pb)), (Ok(x), Ok(y)) if x == y)
    }
}

/// Whether `meta` is this process's standard output.
fn is_stdout(meta: &fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::fd::AsFd as _;
        use std::os::unix::fs::MetadataExt as _;
        io::stdout()
            .as_fd()
            .try_clone_to_owned()
            .map(fs::File::from)
            .and_then(|f| f.metadata())
            .is_ok_and(|s| s.dev() == meta.dev() && s.ino() == meta.ino())
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        false
    }
}

/// Whether `meta` is a FIFO or a character device (written through, not replaced).
fn is_stream(meta: &fs::Metadata) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        let t = meta.file_type();
        t.is_fifo() || t.is_char_device()
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        false
    }
}

/// What kind of file `meta` is, for a message.
fn kind_name(meta: &fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        let t = meta.file_type();
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    let _ = meta;
    "not a plain file"
}

/// Holding the termination signals while a temporary file exists.
mod signals {
    /// While alive, SIGINT, SIGTERM, SIGHUP, SIGQUIT and SIGXFSZ are blocked for the calling
    /// thread; dropping it restores the previous mask, and a signal that arrived meanwhile is
    /// then delivered (and ends the process, by default, with nothing left behind). A write
    /// past the file-size limit (`ulimit -f`) fails with EFBIG while SIGXFSZ is blocked, so
    /// the temporary file is removed before the signal is delivered.
    #[cfg(unix)]
    pub struct Hold(Option<libc::sigset_t>);

    /// Blocks the signals until the result is dropped.
    #[cfg(unix)]
    pub fn hold() -> Hold {
        // SAFETY: the sets are plain values initialised by `sigemptyset` and
        // `pthread_sigmask` before use; the calls only change this thread's signal mask.
        unsafe {
            let mut set: libc::sigset_t = std::mem::zeroed();
            let mut old: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            for s in [
                libc::SIGINT,
                libc::SIGTERM,
                libc::SIGHUP,
                libc::SIGQUIT,
                libc::SIGXFSZ,
            ] {
                libc::sigaddset(&mut set, s);
            }
            if libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old) == 0 {
                Hold(Some(old))
            } else {
                Hold(None)
            }
        }
    }

    #[cfg(unix)]
    impl Drop for Hold {
        fn drop(&mut self) {
            if let Some(old) = &self.0 {
                // SAFETY: `old` is the mask `pthread_sigmask` returned in `hold`.
                unsafe {
                    libc::pthread_sigmask(libc::SIG_SETMASK, old, std::ptr::null_mut());
                }
            }
        }
    }

    /// Nothing to hold where there are no POSIX signals.
    #[cfg(not(unix))]
    pub struct Hold;

    /// Does nothing.
    #[cfg(not(unix))]
    pub fn hold() -> Hold {
        Hold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh scratch folder for one test.
    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mirror-write-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).expect("scratch folder");
        d
    }

    /// The temporary files left in `dir`.
    fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .expect("readable")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp"))
            .collect()
    }

    #[test]
    fn creates_and_replaces_without_leftovers() {
        let dir = scratch("replace");
        let p = dir.join("out.rs");
        write_atomic(&p, b"one", &[]).expect("created");
        assert_eq!(fs::read(&p).expect("read"), b"one");
        write_atomic(&p, b"two", &[]).expect("replaced");
        assert_eq!(fs::read(&p).expect("read"), b"two");
        assert_eq!(leftovers(&dir), Vec::<String>::new());
        let _ = fs::remove_dir_all(&dir);
    }

    #[cfg(unix)]
    #[test]
    fn planted_links_at_the_old_temporary_names_are_not_followed() {
        use std::os::unix::fs::symlink;
        let dir = scratch("planted");
        let victim = dir.join("victim");
        fs::write(&victim, "precious").expect("victim");
        let pid = std::process::id();
        // The names the CLI (`.NAME.tmpPID`) and the Builder (`NAME.tmpPID`) used to write.
        for name in [format!(".out.rs.tmp{pid}"), format!("out.tmp{pid}")] {
            symlink(&victim, dir.join(name)).expect("planted link");
        }
        let p = dir.join("out.rs");
        write_atomic(&p, b"generated", &[]).expect("written");
        assert_eq!(fs::read(&p).expect("read"), b"generated");
        assert_eq!(fs::read(&victim).expect("victim"), b"precious");
        assert!(!fs::symlink_metadata(&p)
            .expect("out")
            .file_type()
            .is_symlink());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_leaves_no_temporary_file() {
        let dir = scratch("failed");
        // The rename over a non-empty folder fails after the temporary file was written.
        let target = dir.join("full");
        fs::create_dir_all(target.join("x")).expect("folder");
        assert!(replace(&target, b"data", None).is_err());
        assert_eq!(leftovers(&dir), Vec::<String>::new());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn inputs_and_directories_are_refused() {
        let dir = scratch("refused");
        let input = dir.join("spec.toml");
        fs::write(&input, "[device]").expect("input");
        let e = write_atomic(&input, b"rust", &[input.as_path()]).expect_err("the input");
        assert!(matches!(e, WriteError::Refused { .. }), "{e}");
        assert!(e.to_string().contains("is the input"), "{e}");
        assert_eq!(fs::read(&input).expect("input"), b"[device]");
        let e = write_atomic(&dir, b"rust", &[]).expect_err("a folder");
        assert!(
            e.to_string().ends_with("error: is a directory, not a file"),
            "{e}"
        );
        let _ = fs::remove_dir_all(&dir);
    }

    #[cfg(unix)]
    #[test]
    fn permissions_of_a_replaced_file_are_kept() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = scratch("perms");
        let p = dir.join("out.rs");
        fs::write(&p, "old").expect("old");
        fs::set_permissions(&p, fs::Permissions::from_mode(0o600)).expect("chmod");
        write_atomic(&p, b"new", &[]).expect("replaced");
        let mode = fs::metadata(&p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        // A new file gets the mode `File::create` would give it (0o666 less the umask), not
        // the temporary file's private 0o600.
        let q = dir.join("new.rs");
        write_atomic(&q, b"new", &[]).expect("created");
        let plain = dir.join("plain");
        fs::File::create(&plain).expect("plain file");
        let mode = |p: &Path| fs::metadata(p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode(&q), mode(&plain));
        let _ = fs::remove_dir_all(&dir);
    }
}
