//! Files written so that a failure leaves nothing behind: every output goes to a temporary
//! file in the same folder (same file system, so the rename is atomic) and is renamed over
//! its path only when it is complete. A full disk, a killed process or an error half way
//! leaves the old file (or none) and removes the temporary one. Errors name the file.
//!
//! A path that is not a plain file (`/dev/null`, a terminal, a pipe), or that is one of the
//! process's file descriptors (`/dev/stdout`, whatever the shell connected it to), is
//! appended to in place instead: a rename would put a plain file where the device or pipe
//! was, or replace the file of a `>>` redirection. A symlink to a plain file keeps the link:
//! its target is replaced.
//!
//! The path `-` is standard output, written in place like `/dev/stdout`.
//!
//! [`CsvOut`] is a CSV writer over such a file. Also [`check_writable`], which a command
//! runs on its output paths before any work.

use crate::error::{is_standard_stream, standard_stream, Error, Result, Stream};
use crate::fingerprint::Fingerprint;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A file being written; [`AtomicFile::commit`] puts it in place, dropping it uncommitted
/// removes it.
pub struct AtomicFile {
    path: PathBuf,
    /// The temporary file renamed over the path's target on commit; `None` when the path is
    /// written in place ([`Destination::InPlace`]).
    tmp: Option<(PathBuf, PathBuf)>,
    file: Option<BufWriter<File>>,
    /// The fingerprint of every byte written, when asked for ([`AtomicFile::fingerprinted`]).
    written: Option<Fingerprint>,
}

/// Where an output path's bytes go.
enum Destination {
    /// A temporary file beside `target` (the path with its symlinks resolved, or the path
    /// itself when it does not exist yet), renamed over `target` when complete.
    Replace { target: PathBuf },
    /// The path itself, appended to: it exists and is not a plain file (a device, a pipe, a
    /// socket), or it is a process's file descriptor ([`is_descriptor`]), where appending
    /// keeps what a `>>` redirection's file already holds.
    InPlace,
}

/// Whether `path` reaches one of a process's file descriptors (`/dev/stdout`, `/dev/fd/1`,
/// `/proc/self/fd/1`). What such a path points at is the caller's own open file: a pipe, or
/// a file the shell opened (`> out.csv`, `>> log`), which a replacement would take away.
fn is_descriptor(path: &Path) -> bool {
    let under_proc = |p: &Path| p.starts_with("/proc");
    std::fs::read_link(path).is_ok_and(|target| under_proc(&target))
        || path
            .parent()
            .and_then(|folder| folder.canonicalize().ok())
            .is_some_and(|folder| under_proc(&folder))
}

/// Whether `path` names this process's standard output: `-`, `/dev/stdout` or
/// `/dev/fd/1` (the CLI then sends its report to stderr, so that stdout holds the data).
pub fn names_standard_output(path: &Path) -> bool {
    is_standard_stream(path) || path == Path::new("/dev/stdout") || path == Path::new("/dev/fd/1")
}

impl Destination {
    fn of(path: &Path) -> Self {
        if is_standard_stream(path) || is_descriptor(path) {
            return Self::InPlace;
        }
        match std::fs::metadata(path) {
            Ok(m) if !m.is_file() => Self::InPlace,
            Ok(_) => Self::Replace {
                target: path.canonicalize().unwrap_or_else(|_| path.into()),
            },
            Err(_) => Self::Replace {
                target: path.into(),
            },
        }
    }
}

fn file_error(path: &Path, what: &str, e: std::io::Error) -> Error {
    Error::File {
        path: path.into(),
        message: format!("cannot {what}: {e}"),
    }
}

/// A temporary name beside `path` that keeps its extension (plotters picks the format by
/// it) and that no user file has: `.NAME.ridepop-PID-N.EXT`.
fn temporary_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let stem = path
        .file_stem()
        .map_or("out".into(), |s| s.to_string_lossy().to_string());
    let ext = path
        .extension()
        .map_or(String::new(), |e| format!(".{}", e.to_string_lossy()));
    let name = format!(".{stem}.ridepop-{}-{n}{ext}", std::process::id());
    path.with_file_name(name)
}

impl AtomicFile {
    /// Starts writing `path` (its folder must exist).
    pub fn create(path: &Path) -> Result<Self> {
        if path.is_dir() {
            return Err(Error::File {
                path: path.into(),
                message: "is a folder: give a file name".into(),
            });
        }
        let (file, tmp) = match Destination::of(path) {
            Destination::InPlace => {
                let file = if is_standard_stream(path) {
                    standard_stream(Stream::Output)
                } else {
                    std::fs::OpenOptions::new().append(true).open(path)
                }
                .map_err(|e| file_error(path, "open it for writing", e))?;
                (file, None)
            }
            Destination::Replace { target } => {
                let tmp = temporary_path(&target);
                let file = std::fs::OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .open(&tmp)
                    .map_err(|e| file_error(path, "create it", e))?;
                (file, Some((tmp, target)))
            }
        };
        Ok(Self {
            path: path.into(),
            tmp,
            file: Some(BufWriter::new(file)),
            written: None,
        })
    }

    /// Keeps a fingerprint of every byte written from now on ([`AtomicFile::fingerprint`]),
    /// as a shard part's manifest records it.
    pub fn fingerprinted(mut self) -> Self {
        self.written = Some(Fingerprint::new());
        self
    }

    /// The fingerprint of the bytes written so far, if [`AtomicFile::fingerprinted`].
    pub fn fingerprint(&self) -> Option<String> {
        self.written.as_ref().map(Fingerprint::hex)
    }

    /// The path being written (for writers that take a path, like plotters): the temporary
    /// file, or the path itself when it is written in place.
    pub fn temporary(&self) -> &Path {
        self.tmp.as_ref().map_or(&self.path, |(tmp, _)| tmp)
    }

    /// Flushes the data to disk and renames the file into place (in place: flushes it).
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("not committed yet");
        let file = file
            .into_inner()
            .map_err(|e| file_error(&self.path, "write it", e.into_error()))?;
        let Some((tmp, target)) = self.tmp.take() else {
            return Ok(());
        };
        let replaced = file
            .sync_all()
            .and_then(|()| {
                drop(file);
                std::fs::rename(&tmp, &target)
            })
            .map_err(|e| file_error(&self.path, "write it", e));
        if replaced.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        replaced
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.as_mut().expect("not committed yet").write(buf)?;
        if let Some(h) = &mut self.written {
            h.bytes(&buf[..n]);
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().expect("not committed yet").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        drop(self.file.take());
        // Uncommitted: the temporary file goes (a path written in place is left alone).
        if let Some((tmp, _)) = self.tmp.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// A CSV file written atomically ([`crate::atomic`]): nothing appears at its path unless
/// every record was written. Errors name the file.
pub struct CsvOut {
    w: csv::Writer<AtomicFile>,
    path: PathBuf,
}

impl CsvOut {
    pub fn create(path: &Path) -> Result<Self> {
        Ok(Self::over(AtomicFile::create(path)?))
    }

    /// A CSV writer over `file` (one made [`AtomicFile::fingerprinted`], say).
    pub fn over(file: AtomicFile) -> Self {
        Self {
            path: file.path.clone(),
            w: csv::Writer::from_writer(file),
        }
    }

    pub fn record<I, T>(&mut self, record: I) -> Result<()>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.w.write_record(record).map_err(|e| Error::File {
            path: self.path.clone(),
            message: format!("cannot write it: {e}"),
        })
    }

    /// The fingerprint of the records written so far, if the file is
    /// [`AtomicFile::fingerprinted`].
    pub fn fingerprint(&mut self) -> Result<Option<String>> {
        self.w
            .flush()
            .map_err(|e| file_error(&self.path, "write it", e))?;
        Ok(self.w.get_ref().fingerprint())
    }

    /// Puts the file in place.
    pub fn commit(self) -> Result<()> {
        let path = self.path;
        self.w
            .into_inner()
            .map_err(|e| Error::File {
                path: path.clone(),
                message: format!("cannot write it: {}", e.error()),
            })?
            .commit()
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)
        .map_err(|e| file_error(path, "write it", e))?;
    f.commit()
}

/// Whether `path` is written as a plain file (a temporary file renamed over it), not in
/// place: false for a device, a pipe or a file descriptor such as `/dev/stdout`.
pub fn is_plain_file_output(path: &Path) -> bool {
    matches!(Destination::of(path), Destination::Replace { .. })
}

/// Whether `a` and `b` name the same file, existing or not: their folders with symlinks
/// resolved, and the same name in them (or the same file, through symlinks).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let resolved = |p: &Path| {
        p.canonicalize().ok().or_else(|| {
            let folder = match p.parent() {
                Some(f) if !f.as_os_str().is_empty() => f,
                _ => Path::new("."),
            };
            Some(folder.canonicalize().ok()?.join(p.file_name()?))
        })
    };
    match (resolved(a), resolved(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Checks, before any work, that `path` can be written: its folder exists, it is not a
/// folder, a temporary file can be created beside it, and it is none of `inputs` (an output
/// over an input would destroy it). `flag` names the option in the error.
pub fn check_writable(flag: &str, path: &Path, inputs: &[&Path]) -> Result<()> {
    let refuse = |message: String| Error::File {
        path: path.into(),
        message,
    };
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !folder.is_dir() {
        return Err(refuse(format!(
            "{flag}: the folder {} does not exist",
            folder.display()
        )));
    }
    if path.is_dir() {
        return Err(refuse(format!("{flag}: is a folder; give a file name")));
    }
    if is_standard_stream(path) {
        return Ok(());
    }
    if let Some(input) = inputs.iter().find(|i| same_file(path, i)) {
        return Err(refuse(format!(
            "{flag} is the input file {}: writing it would destroy the input; choose another name",
            input.display()
        )));
    }
    match Destination::of(path) {
        // Opening a pipe to probe it would block until a reader comes, and closing it would
        // end the reader's input: it is opened once, when the output is written.
        Destination::InPlace => {}
        // Proves the folder is writable (the probe is removed on drop).
        Destination::Replace { .. } => {
            drop(AtomicFile::create(path).map_err(|e| refuse(format!("{flag}: {e}")))?)
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.csv");
        std::fs::write(&path, "old").unwrap();
        {
            let mut f = AtomicFile::create(&path).unwrap();
            f.write_all(b"half").unwrap();
            // dropped without commit: an error half way
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_file(&path, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn a_pipe_is_written_in_place_and_stays_a_pipe() {
        use std::io::Read;
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("out.csv");
        let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || {
                let mut text = String::new();
                File::open(fifo).unwrap().read_to_string(&mut text).unwrap();
                text
            })
        };
        check_writable("--out", &fifo, &[]).unwrap();
        let mut out = CsvOut::create(&fifo).unwrap();
        out.record(["a", "b"]).unwrap();
        out.commit().unwrap();
        // Checked before the reader is joined: had the pipe been replaced, the reader would
        // wait for a writer forever.
        let kind = std::fs::symlink_metadata(&fifo).unwrap().file_type();
        assert!(kind.is_fifo(), "the pipe was replaced by {kind:?}");
        assert_eq!(reader.join().unwrap(), "a,b\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_keeps_pointing_at_its_replaced_target() {
        let dir = tempfile::tempdir().unwrap();
        let (target, link) = (dir.path().join("real.csv"), dir.path().join("link.csv"));
        std::fs::write(&target, "old").unwrap();
        std::os::unix::fs::symlink(&target, &link).unwrap();
        check_writable("--out", &link, &[]).unwrap();
        write_file(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn unwritable_and_input_paths_are_refused_before_work() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("designs.csv");
        std::fs::write(&input, "k_s\n1\n").unwrap();
        let e = check_writable("--out", &input, &[&input])
            .unwrap_err()
            .to_string();
        assert!(e.contains("input file"), "{e}");
        let e = check_writable("--out", &dir.path().join("no/such/f.csv"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not exist"), "{e}");
        check_writable("--out", &dir.path().join("f.csv"), &[&input]).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
