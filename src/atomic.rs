//! Files written so that a failure leaves nothing behind: every output goes to a temporary
//! file in the same folder (same file system, so the rename is atomic) and is renamed over
//! its path only when it is complete. A full disk, a killed process or an error half way
//! leaves the old file (or none) and removes the temporary one. Errors name the file.
//!
//! [`CsvOut`] is a CSV writer over such a file. Also [`check_writable`], which a command
//! runs on its output paths before any work.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A file being written; [`AtomicFile::commit`] puts it in place, dropping it uncommitted
/// removes it.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<BufWriter<File>>,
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
        let tmp = temporary_path(path);
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| file_error(path, "create it", e))?;
        Ok(Self {
            path: path.into(),
            tmp,
            file: Some(BufWriter::new(file)),
        })
    }

    /// The temporary path being written (for writers that take a path, like plotters).
    pub fn temporary(&self) -> &Path {
        &self.tmp
    }

    /// Flushes the data to disk and renames the file into place.
    pub fn commit(mut self) -> Result<()> {
        let file = self.file.take().expect("not committed yet");
        let file = file
            .into_inner()
            .map_err(|e| file_error(&self.path, "write it", e.into_error()))?;
        file.sync_all()
            .map_err(|e| file_error(&self.path, "write it", e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| file_error(&self.path, "write it", e))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.as_mut().expect("not committed yet").write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().expect("not committed yet").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // After a commit the temporary name is gone and this fails quietly.
        drop(self.file.take());
        let _ = std::fs::remove_file(&self.tmp);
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
        Ok(Self {
            w: csv::Writer::from_writer(AtomicFile::create(path)?),
            path: path.into(),
        })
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
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    if let Some(input) = inputs.iter().find(|i| same(path, i)) {
        return Err(refuse(format!(
            "{flag} is the input file {}: writing it would destroy the input; choose another name",
            input.display()
        )));
    }
    // Proves the folder is writable (the probe is removed on drop).
    drop(AtomicFile::create(path).map_err(|e| refuse(format!("{flag}: {e}")))?);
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
