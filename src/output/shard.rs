//! Sharded outputs: a run's rows split into N contiguous parts that separate processes (or
//! Slurm array tasks) write, each with a manifest beside it, and the merge that checks the
//! parts belong together and writes a file identical byte for byte to the single-process
//! output.
//!
//! Shard K of N (1-based) owns rows `[⌊(K−1)·T/N⌋, ⌊K·T/N⌋)` of the T rows the unsharded
//! command would write, in the same order. Its manifest (`PART.manifest.json`) records the
//! command, a hash of everything that decides the rows (input file bytes, resolved config,
//! backend, ridepop version), K, N, the row range and a hash of the part's own bytes, so a
//! part edited or damaged after it was written is refused by the merge.

use crate::atomic::write_file;
use crate::error::{Error, Result};
use crate::fingerprint::{Fingerprint, FingerprintedReader};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

/// Shard `k` of `n` (1-based), as `--shard K/N` gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

/// The most shards a run may be split into.
pub const MAX_SHARDS: usize = 100_000;

impl Shard {
    /// Parses `K/N` with 1 ≤ K ≤ N.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || {
            Error::Invalid(format!(
                "--shard `{text}` is not valid: expected K/N with 1 <= K <= N <= {MAX_SHARDS}, e.g. --shard 3/8"
            ))
        };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || k > n || n > MAX_SHARDS {
            return Err(bad());
        }
        Ok(Self { k, n })
    }

    /// The rows of `total` this shard owns.
    pub fn rows(&self, total: usize) -> Range<usize> {
        let at = |k: usize| (k as u128 * total as u128 / self.n as u128) as usize;
        at(self.k - 1)..at(self.k)
    }
}

/// The items (designs) a row range needs when each item has `per_item` rows.
pub fn items_for(rows: &Range<usize>, per_item: usize) -> Range<usize> {
    if rows.is_empty() || per_item == 0 {
        return 0..0;
    }
    rows.start / per_item..(rows.end - 1) / per_item + 1
}

/// What a shard's manifest records.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    pub ridepop: String,
    pub command: String,
    /// FNV-1a 64 of every input that decides the rows, as hex.
    pub inputs: String,
    pub shard: usize,
    pub shards: usize,
    pub first_row: usize,
    pub end_row: usize,
    pub total_rows: usize,
    /// FNV-1a 64 of the part file's bytes, as hex ([`Fingerprint`]). Absent in the manifests
    /// of builds before it was recorded; such parts are merged without the check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part: Option<String>,
}

/// A stable 64-bit hash (FNV-1a) of `parts`, each length-prefixed, as 16 hex digits.
pub fn inputs_hash(parts: &[&[u8]]) -> String {
    let mut h = Fingerprint::new();
    for p in parts {
        h.piece(p);
    }
    h.hex()
}

/// Where a part's manifest lives: beside it, `PART.manifest.json`.
pub fn manifest_path(part: &Path) -> PathBuf {
    let mut name = part.as_os_str().to_owned();
    name.push(".manifest.json");
    PathBuf::from(name)
}

/// Writes the manifest of `part`.
pub fn write_manifest(part: &Path, m: &Manifest) -> Result<()> {
    let text = serde_json::to_string_pretty(m).expect("a manifest serialises");
    write_file(&manifest_path(part), text.as_bytes())
}

fn read_manifest(part: &Path) -> Result<Manifest> {
    let path = manifest_path(part);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::File {
        path: part.into(),
        message: format!(
            "has no readable manifest {} ({e}): was it written with --shard?",
            path.display()
        ),
    })?;
    serde_json::from_str(&text).map_err(|e| Error::File {
        path: path.clone(),
        message: format!("not a ridepop shard manifest: {e}"),
    })
}

/// Checks that `parts` are every shard of one run, once each, and writes their rows to
/// `out` (one header): the bytes the unsharded command writes. Returns the rows written.
pub fn merge(parts: &[PathBuf], out: &Path) -> Result<usize> {
    // A part that does not exist, or has no manifest beside it (a task that stopped early
    // leaves at most one of the two), is a missing shard, reported below with the shards
    // that are missing; any other unreadable part is an error of its own.
    let finished = |p: &PathBuf| p.is_file() && manifest_path(p).exists();
    let absent: Vec<&PathBuf> = parts.iter().filter(|p| !finished(p)).collect();
    let parts: Vec<PathBuf> = parts.iter().filter(|p| finished(p)).cloned().collect();
    if parts.is_empty() {
        return Err(match absent.first() {
            None => Error::Invalid("merge needs the shard files to merge".into()),
            Some(p) if p.exists() => read_manifest(p)
                .err()
                .unwrap_or_else(|| Error::Invalid("no finished shard to merge".into())),
            Some(p) => Error::Invalid(format!("none of the parts exists (first: {})", p.display())),
        });
    }
    let manifests: Vec<Manifest> = parts
        .iter()
        .map(|p| read_manifest(p))
        .collect::<Result<_>>()?;
    let first = &manifests[0];
    for (m, p) in manifests.iter().zip(&parts).skip(1) {
        let same = m.ridepop == first.ridepop
            && m.command == first.command
            && m.inputs == first.inputs
            && m.shards == first.shards
            && m.total_rows == first.total_rows;
        if !same {
            return Err(Error::File {
                path: p.clone(),
                message: format!(
                    "is from another run than {} ({} {} of {} shards, inputs {}, not {} {} of {} shards, inputs {}): merge only the parts of one run",
                    parts[0].display(),
                    m.command, m.ridepop, m.shards, m.inputs,
                    first.command, first.ridepop, first.shards, first.inputs
                ),
            });
        }
    }
    let mut by_shard: Vec<Option<usize>> = vec![None; first.shards];
    for (i, m) in manifests.iter().enumerate() {
        let expected = Shard {
            k: m.shard,
            n: m.shards,
        };
        if m.shard == 0
            || m.shard > m.shards
            || expected.rows(m.total_rows) != (m.first_row..m.end_row)
        {
            return Err(Error::File {
                path: manifest_path(&parts[i]),
                message: "corrupt manifest: its row range is not its shard's".into(),
            });
        }
        if let Some(j) = by_shard[m.shard - 1] {
            return Err(Error::File {
                path: parts[i].clone(),
                message: format!(
                    "is shard {}/{} again (also {}): give each shard once",
                    m.shard,
                    m.shards,
                    parts[j].display()
                ),
            });
        }
        by_shard[m.shard - 1] = Some(i);
    }
    let missing: Vec<usize> = (1..=first.shards)
        .filter(|k| by_shard[k - 1].is_none())
        .collect();
    if !missing.is_empty() {
        let absent_note = if absent.is_empty() {
            String::new()
        } else {
            format!(
                " ({} absent or without a manifest: {})",
                absent.len(),
                absent
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let n = first.shards;
        let (which, rerun) = if missing.len() == 1 {
            (
                format!("shard {}/{n} of this run is", missing[0]),
                format!("--shard {}/{n}", missing[0]),
            )
        } else {
            (
                format!(
                    "shards {} of {n} of this run are",
                    ranges(&missing, "–", ", ")
                ),
                format!("--shard K/{n} for each"),
            )
        };
        return Err(Error::Invalid(format!(
            "{which} missing{absent_note}: rerun the command with {rerun} (a Slurm array: sbatch --array={} array.sh) and merge again",
            ranges(&missing, "-", ",")
        )));
    }
    if let Some(p) = absent.first() {
        return Err(Error::File {
            path: (*p).clone(),
            message: "does not exist or has no manifest, though every shard is present elsewhere: leave it out".into(),
        });
    }
    let mut file = crate::atomic::AtomicFile::create(out)?;
    let write_err = |e: std::io::Error| Error::File {
        path: out.into(),
        message: format!("cannot write it: {e}"),
    };
    let parts = &parts[..];
    let mut header: Option<String> = None;
    let mut written = 0usize;
    for i in by_shard.into_iter().flatten() {
        let part = &parts[i];
        let read_err = |e: std::io::Error| Error::File {
            path: part.clone(),
            message: format!("cannot read it: {e}"),
        };
        // The part's bytes are fingerprinted as they are read.
        let mut reader = std::io::BufReader::with_capacity(
            1 << 20,
            FingerprintedReader::new(std::fs::File::open(part).map_err(read_err)?),
        );
        let mut lines = (&mut reader).split(b'\n');
        let head = lines
            .next()
            .transpose()
            .map_err(read_err)?
            .unwrap_or_default();
        let head = String::from_utf8_lossy(&head).to_string();
        match &header {
            None => {
                file.write_all(head.as_bytes()).map_err(write_err)?;
                file.write_all(b"\n").map_err(write_err)?;
                header = Some(head);
            }
            Some(h) if *h != head => {
                return Err(Error::File {
                    path: part.clone(),
                    message: "its header differs from the first part's".into(),
                })
            }
            Some(_) => {}
        }
        let mut rows = 0usize;
        for line in lines {
            let line = line.map_err(read_err)?;
            if line.is_empty() {
                continue;
            }
            file.write_all(&line).map_err(write_err)?;
            file.write_all(b"\n").map_err(write_err)?;
            rows += 1;
        }
        let m = &manifests[i];
        if rows != m.end_row - m.first_row {
            return Err(Error::File {
                path: part.clone(),
                message: format!(
                    "has {rows} rows where its manifest says {} (a truncated or edited part): rerun --shard {}/{}",
                    m.end_row - m.first_row,
                    m.shard,
                    m.shards
                ),
            });
        }
        if let Some(recorded) = &m.part {
            if *recorded != reader.get_ref().fingerprint() {
                return Err(Error::File {
                    path: part.clone(),
                    message: format!(
                        "its bytes are not those its manifest recorded (edited or damaged after it was written): rerun --shard {}/{}",
                        m.shard, m.shards
                    ),
                });
            }
        }
        written += rows;
    }
    file.commit()?;
    Ok(written)
}

/// Ascending `k` as runs: `2-5,7` with `dash` "-" and `sep` "," (Slurm's `--array` form), or
/// `2–5, 7` for a message. Two hundred missing shards read as one range, not a list.
fn ranges(k: &[usize], dash: &str, sep: &str) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < k.len() {
        let mut j = i;
        while j + 1 < k.len() && k[j + 1] == k[j] + 1 {
            j += 1;
        }
        out.push(if j > i {
            format!("{}{dash}{}", k[i], k[j])
        } else {
            k[i].to_string()
        });
        i = j + 1;
    }
    out.join(sep)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_shards_read_as_runs() {
        assert_eq!(ranges(&[2, 3, 4, 5, 7, 9, 10], "-", ","), "2-5,7,9-10");
        assert_eq!(ranges(&[3], "–", ", "), "3");
        assert_eq!(ranges(&(2..=200).collect::<Vec<_>>(), "-", ","), "2-200");
    }

    #[test]
    fn shards_cover_every_row_once_in_order() {
        for total in [0, 1, 7, 100, 1001] {
            for n in [1, 2, 3, 8, 13] {
                let mut next = 0;
                for k in 1..=n {
                    let r = Shard { k, n }.rows(total);
                    assert_eq!(r.start, next);
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
        assert_eq!(items_for(&(5..12), 4), 1..3);
        assert_eq!(items_for(&(8..12), 4), 2..3);
        assert!(Shard::parse("0/4").is_err() && Shard::parse("5/4").is_err());
        assert_eq!(Shard::parse("3/8").unwrap(), Shard { k: 3, n: 8 });
    }
}
