//! Road profiles (SPEC §2): every road is a spatial profile z(x) on a uniform grid
//! `x_k = k·dx`, sampled by a vehicle at `x = v·t` with linear interpolation, so one profile
//! serves every speed of a sweep.

use crate::error::{Error, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// ISO 8608 reference spatial frequency n0 (cycle/m).
pub const ISO_N0: f64 = 0.1;
/// ISO 8608 low cut-off n00 (cycle/m) that keeps the displacement variance finite.
pub const ISO_N00: f64 = 0.011;

/// Geometric-mean `G_d(n0)` (m³) of ISO 8608 class `letter` (A–H).
pub fn iso8608_class_gd(letter: &str) -> Result<f64> {
    const CLASSES: &str = "ABCDEFGH";
    let upper = letter.trim().to_ascii_uppercase();
    match (upper.len(), CLASSES.find(&upper)) {
        (1, Some(i)) => Ok(16e-6 * 4f64.powi(i as i32)),
        _ => Err(Error::Road(format!(
            "unknown ISO 8608 class `{letter}`: expected one letter A–H"
        ))),
    }
}

/// The most samples one road profile may have (8 bytes each): 2.5·10⁷ is 125 km at the
/// default 5 mm grid.
pub const MAX_ROAD_SAMPLES: usize = 25_000_000;

/// The kinds of road, as users name them in `--road` and `road.kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RoadKind {
    /// ISO 8608 random road of a class A–H.
    Iso8608,
    /// The seed paper's literal random-road equation.
    Paper,
    /// A step.
    Step,
    /// A (1 − cos) bump.
    Bump,
    /// A measured profile from a CSV.
    File,
}

impl RoadKind {
    /// Every kind, in the order help texts list them.
    pub const ALL: [RoadKind; 5] = [
        Self::Iso8608,
        Self::Paper,
        Self::Step,
        Self::Bump,
        Self::File,
    ];

    /// Whether a road seed changes the profile: only the random roads (iso8608, paper) have
    /// one; a step, a bump or a file is the same road for every seed.
    pub fn is_random(self) -> bool {
        matches!(self, Self::Iso8608 | Self::Paper)
    }

    /// The name users write.
    pub fn name(self) -> &'static str {
        match self {
            Self::Iso8608 => "iso8608",
            Self::Paper => "paper",
            Self::Step => "step",
            Self::Bump => "bump",
            Self::File => "file",
        }
    }
}

impl std::fmt::Display for RoadKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What kind of road to build; lengths in m, heights in m.
#[derive(Clone, Debug, PartialEq)]
pub enum RoadSpec {
    /// ISO 8608 random road, `G_d(n) = gd_n0·n0²/(n² + n00²)`, as an exact AR(1) sequence.
    Iso8608 { gd_n0: f64, n0: f64, n00: f64 },
    /// The seed paper's literal equation `dz/dx + 2π·n0·z = √S_q·w(x)`.
    Paper { sq: f64, n0: f64 },
    /// A step of height `height` at distance `x0`.
    Step { height: f64, x0: f64 },
    /// One (1 − cos) bump of height `height` and length `length` starting at `x0`.
    Bump { height: f64, length: f64, x0: f64 },
    /// A measured profile from a CSV with header `x,z`.
    File { path: PathBuf },
}

impl RoadSpec {
    /// The short name used on the CLI and in configs.
    pub fn kind(&self) -> RoadKind {
        match self {
            RoadSpec::Iso8608 { .. } => RoadKind::Iso8608,
            RoadSpec::Paper { .. } => RoadKind::Paper,
            RoadSpec::Step { .. } => RoadKind::Step,
            RoadSpec::Bump { .. } => RoadKind::Bump,
            RoadSpec::File { .. } => RoadKind::File,
        }
    }

    /// Whether the road seed changes the profile.
    pub fn is_random(&self) -> bool {
        matches!(self, RoadSpec::Iso8608 { .. } | RoadSpec::Paper { .. })
    }

    /// The AR(1) coefficients `(φ, σ)` of a random road at grid step `dx`, if it is random.
    pub fn ar1(&self, dx: f64) -> Option<(f64, f64)> {
        match *self {
            RoadSpec::Iso8608 { gd_n0, n0, n00 } => {
                let var = PI * gd_n0 * n0 * n0 / (2.0 * n00);
                Some(((-2.0 * PI * n00 * dx).exp(), var.sqrt()))
            }
            RoadSpec::Paper { sq, n0 } => {
                let var = sq / (4.0 * PI * n0);
                Some(((-2.0 * PI * n0 * dx).exp(), var.sqrt()))
            }
            _ => None,
        }
    }

    /// One-sided displacement PSD `G_d(n)` (m³) of a random road at spatial frequency `n`
    /// (cycle/m), for the continuous process the AR(1) sequence samples.
    pub fn psd(&self, n: f64) -> Option<f64> {
        match *self {
            RoadSpec::Iso8608 { gd_n0, n0, n00 } => Some(gd_n0 * n0 * n0 / (n * n + n00 * n00)),
            // dz/dx + a z = √S_q w ⇒ two-sided S(κ) = S_q / (a² + κ²), κ = 2πn; one-sided in n:
            // G(n) = 2·2π·S(2πn) = S_q / (π·(n0² + n²)).
            RoadSpec::Paper { sq, n0 } => Some(sq / (PI * (n0 * n0 + n * n))),
            _ => None,
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |what: &str, v: f64, valid: &str| {
            Err(Error::Road(format!(
                "{what} = {v} is not valid: expected {valid}"
            )))
        };
        match *self {
            RoadSpec::Iso8608 { gd_n0, n0, n00 } => {
                if !(gd_n0 > 0.0 && gd_n0.is_finite()) {
                    return bad("gd_n0", gd_n0, "> 0 m³");
                }
                if !(n0 > 0.0) {
                    return bad("n0", n0, "> 0 cycle/m");
                }
                if !(n00 > 0.0) {
                    return bad("n00", n00, "> 0 cycle/m");
                }
            }
            RoadSpec::Paper { sq, n0 } => {
                if !(sq > 0.0) {
                    return bad("sq", sq, "> 0 m³");
                }
                if !(n0 > 0.0) {
                    return bad("n0", n0, "> 0 cycle/m");
                }
            }
            RoadSpec::Step { height, x0 } => {
                if !height.is_finite() {
                    return bad("height", height, "a finite height in m");
                }
                if !(x0 >= 0.0) {
                    return bad("x0", x0, ">= 0 m");
                }
            }
            RoadSpec::Bump { height, length, x0 } => {
                if !height.is_finite() {
                    return bad("height", height, "a finite height in m");
                }
                if !(length > 0.0) {
                    return bad("length", length, "> 0 m");
                }
                if !(x0 >= 0.0) {
                    return bad("x0", x0, ">= 0 m");
                }
            }
            RoadSpec::File { .. } => {}
        }
        Ok(())
    }
}

/// A road profile: heights `z` (m) at `x_k = k·dx`.
#[derive(Clone, Debug, PartialEq)]
pub struct RoadProfile {
    /// Grid step (m).
    pub dx: f64,
    /// Heights (m).
    pub z: Vec<f64>,
}

impl RoadProfile {
    /// Builds the profile of `spec` over at least `length` m at grid step `dx` (m). For random
    /// roads `seed` selects the realisation, reproducibly on every machine (ChaCha12).
    pub fn generate(spec: &RoadSpec, seed: u64, length: f64, dx: f64) -> Result<Self> {
        spec.validate()?;
        if let RoadSpec::File { path } = spec {
            return Self::from_csv(path);
        }
        if !(dx > 0.0 && dx.is_finite()) {
            return Err(Error::Road(format!(
                "dx = {dx} is not valid: expected > 0 m (default 0.005)"
            )));
        }
        if !(length >= 0.0 && length.is_finite()) {
            return Err(Error::Road(format!(
                "length = {length} is not valid: expected >= 0 m"
            )));
        }
        // Two points past the end so that interpolation at exactly x = length is in range.
        let samples = (length / dx).ceil() + 2.0;
        if samples > MAX_ROAD_SAMPLES as f64 {
            return Err(Error::Road(format!(
                "{} m at dx = {} m is {samples:.3e} road samples, more than the limit of {} ({} MB): use a larger dx or a shorter road (a run drives speed × duration)",
                crate::error::number(length),
                crate::error::number(dx),
                crate::error::number(MAX_ROAD_SAMPLES as f64),
                MAX_ROAD_SAMPLES * 8 / 1_000_000
            )));
        }
        let n = samples as usize;
        let z = match spec {
            RoadSpec::Iso8608 { .. } | RoadSpec::Paper { .. } => {
                let (phi, sigma) = spec.ar1(dx).expect("random road");
                let innovation = sigma * (1.0 - phi * phi).sqrt();
                let mut rng = ChaCha12Rng::seed_from_u64(seed);
                let mut z = Vec::with_capacity(n);
                let mut zk = sigma
                    * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng);
                for _ in 0..n {
                    z.push(zk);
                    let xi: f64 = StandardNormal.sample(&mut rng);
                    zk = phi * zk + innovation * xi;
                }
                z
            }
            RoadSpec::Step { height, x0 } => (0..n)
                .map(|k| if k as f64 * dx >= *x0 { *height } else { 0.0 })
                .collect(),
            RoadSpec::Bump {
                height,
                length: l,
                x0,
            } => (0..n)
                .map(|k| {
                    let s = k as f64 * dx - x0;
                    if (0.0..=*l).contains(&s) {
                        0.5 * height * (1.0 - (2.0 * PI * s / l).cos())
                    } else {
                        0.0
                    }
                })
                .collect(),
            RoadSpec::File { .. } => unreachable!("handled above"),
        };
        Ok(Self { dx, z })
    }

    /// Reads a CSV with header `x,z` (m). Refuses non-numeric cells, fewer than two rows, an x
    /// that does not start at 0 (where the vehicle starts) and non-uniform spacing, naming
    /// the row.
    pub fn from_csv(path: &Path) -> Result<Self> {
        let file_err = |message: String| Error::File {
            path: path.to_path_buf(),
            message,
        };
        let read_err = |e: std::io::Error| file_err(format!("cannot read road file: {e}"));
        let file = crate::error::open_input(path).map_err(read_err)?;
        // A file that is not plain is read again by the CSV reader, from the start. A pipe
        // (`--road-file <(…)`) cannot be read twice, so the CSV reader alone reads it.
        let (xs, zs) = if file.metadata().map_err(read_err)?.is_file() {
            match plain_rows(&file, MAX_ROAD_SAMPLES).map_err(read_err)? {
                Some(columns) => columns,
                None => {
                    let mut file = file;
                    std::io::Seek::rewind(&mut file).map_err(read_err)?;
                    csv_rows(path, file, MAX_ROAD_SAMPLES)?
                }
            }
        } else {
            csv_rows(path, file, MAX_ROAD_SAMPLES)?
        };
        if xs.len() < 2 {
            return Err(file_err(format!(
                "{}: a road file needs at least 2",
                crate::error::count(xs.len(), "data row")
            )));
        }
        if xs.len() > MAX_ROAD_SAMPLES {
            return Err(too_many_rows(path, MAX_ROAD_SAMPLES));
        }
        if xs[0] != 0.0 {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                row: 2,
                column: "x".into(),
                message: format!(
                    "x starts at {} m: a road file's x must start at 0, where the vehicle starts (subtract {} from every x)",
                    xs[0], xs[0]
                ),
            });
        }
        let dx = (xs[xs.len() - 1] - xs[0]) / (xs.len() - 1) as f64;
        if !(dx > 0.0) {
            return Err(file_err("x must increase down the file".into()));
        }
        for (i, w) in xs.windows(2).enumerate() {
            if ((w[1] - w[0]) - dx).abs() > 1e-6 * dx.max(1e-9) + 1e-9 {
                return Err(Error::Csv {
                    path: path.to_path_buf(),
                    row: i + 3,
                    column: "x".into(),
                    message: format!("spacing {} m differs from the mean spacing {dx} m: the x grid must be uniform", w[1] - w[0]),
                });
            }
        }
        Ok(Self { dx, z: zs })
    }

    /// Length covered by the grid (m).
    pub fn length(&self) -> f64 {
        (self.z.len().saturating_sub(1)) as f64 * self.dx
    }

    /// Height (m) at grid position `p = x/dx` by linear interpolation, clamped to the grid.
    pub fn at_grid(&self, p: f64) -> f64 {
        let last = self.z.len() - 1;
        let p = p.clamp(0.0, last as f64);
        let i = (p as usize).min(last.saturating_sub(1));
        let frac = p - i as f64;
        self.z[i] + frac * (self.z[i + 1] - self.z[i])
    }

    /// Height (m) at distance `x` (m).
    pub fn at(&self, x: f64) -> f64 {
        self.at_grid(x / self.dx)
    }

    /// Writes the profile as CSV `x,z` (m).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let mut w = crate::atomic::CsvOut::create(path)?;
        w.record(["x", "z"])?;
        for (k, z) in self.z.iter().enumerate() {
            w.record([format!("{}", k as f64 * self.dx), format!("{z}")])?;
        }
        w.commit()
    }
}

/// The `x` and `z` columns of a road file in the plain form that `RoadProfile::write_csv` and
/// most tools write: the header `x,z`, then one `number,number` row per line (optionally
/// padded with spaces, `\r\n` line ends allowed, no quotes, no blank lines). `Ok(None)` where
/// anything is not plain, so that the CSV reader reads the file and names the fault. A road
/// file has up to millions of rows, and the CSV machinery (record splitting, UTF-8 checks of
/// each record, trimming) took more time than the number parsing itself. Reads in chunks
/// into one buffer, parses each chunk's two halves on two threads, and stops once it has more
/// than `max_rows` rows.
fn plain_rows(
    mut file: impl std::io::Read,
    max_rows: usize,
) -> std::io::Result<Option<(Vec<f64>, Vec<f64>)>> {
    const CHUNK: usize = 1 << 18;
    let mut buf = vec![0u8; CHUNK];
    let (mut filled, mut header) = (0, true);
    let (mut xs, mut zs) = (Vec::new(), Vec::new());
    loop {
        let n = file.read(&mut buf[filled..])?;
        filled += n;
        let at_end = n == 0;
        // Whole lines only; the tail of a line stays for the next read.
        let whole = match memchr::memrchr(b'\n', &buf[..filled]) {
            _ if at_end => filled,
            Some(last) => last + 1,
            None if filled == buf.len() => return Ok(None), // a line longer than a chunk
            None => continue,
        };
        let Ok(mut text) = std::str::from_utf8(&buf[..whole]) else {
            return Ok(None);
        };
        // Slicing at the byte offsets of `\n` and `,` is safe: both are ASCII. The header
        // line comes first (an empty file fails its check).
        if header {
            let end = memchr::memchr(b'\n', text.as_bytes()).unwrap_or(text.len());
            if without_cr(&text[..end]) != "x,z" {
                return Ok(None);
            }
            header = false;
            text = &text[(end + 1).min(text.len())..];
        }
        // The two halves of a large chunk (split at a line end) on two threads.
        let mid = text.len() / 2;
        let split = match memchr::memchr(b'\n', &text.as_bytes()[mid..]) {
            Some(at) if text.len() > 1 << 16 => mid + at + 1,
            _ => text.len(),
        };
        let (first, second) = text.split_at(split);
        let (a, b) = rayon::join(|| plain_lines(first), || plain_lines(second));
        for part in [a, b] {
            let Some((x, z)) = part else {
                return Ok(None);
            };
            xs.extend(x);
            zs.extend(z);
        }
        if at_end || xs.len() > max_rows {
            return Ok(Some((xs, zs)));
        }
        buf.copy_within(whole..filled, 0);
        filled -= whole;
    }
}

/// The rows of `text`, whole `number,number` lines (the last one may lack its line end);
/// `None` where one is not plain.
fn plain_lines(text: &str) -> Option<(Vec<f64>, Vec<f64>)> {
    let (mut xs, mut zs) = (Vec::new(), Vec::new());
    let mut start = 0;
    for end in memchr::memchr_iter(b'\n', text.as_bytes()).chain([text.len()]) {
        if end == text.len() && start == end {
            break; // after the last line end
        }
        let line = without_cr(&text[start..end]);
        start = end + 1;
        let comma = memchr::memchr(b',', line.as_bytes())?;
        xs.push(plain_number(&line[..comma])?);
        zs.push(plain_number(&line[comma + 1..])?);
    }
    Some((xs, zs))
}

/// The error for a road file of more than `max_rows` rows (its readers stop there).
fn too_many_rows(path: &Path, max_rows: usize) -> Error {
    Error::File {
        path: path.to_path_buf(),
        message: format!(
            "more than {} rows: a road file holds at most that many road samples (use a larger dx or a shorter road)",
            crate::error::number(max_rows as f64)
        ),
    }
}

/// A line without its `\r`, if it ended in `\r\n`.
fn without_cr(line: &str) -> &str {
    line.strip_suffix('\r').unwrap_or(line)
}

/// One cell of a plain row as a finite number; `None` for anything else (a quote, a second
/// comma, an empty cell), left to the CSV reader to report.
fn plain_number(cell: &str) -> Option<f64> {
    cell.trim_matches(' ')
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
}

/// The `x` and `z` columns of a road file read by the CSV reader, which accepts every form
/// of CSV and names the row and column of a fault; refused past `max_rows` rows.
fn csv_rows(
    path: &Path,
    file: impl std::io::Read,
    max_rows: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let file_err = |message: String| Error::File {
        path: path.to_path_buf(),
        message,
    };
    // Cells are trimmed here, not by the reader (see `for_each_csv_row`).
    let mut reader = csv::ReaderBuilder::new().from_reader(file);
    let headers = reader
        .headers()
        .map_err(|e| file_err(format!("cannot read header: {e}")))?
        .clone();
    let cols: Vec<&str> = headers.iter().map(str::trim).collect();
    if cols != ["x", "z"] {
        return Err(file_err(format!(
            "header is `{}`: a road file needs exactly the header `x,z` (m)",
            cols.join(",")
        )));
    }
    let mut xs = Vec::new();
    let mut zs = Vec::new();
    // A road file has up to millions of rows: reading one allocates nothing.
    crate::error::for_each_csv_row(&mut reader, path, |row, record| {
        if xs.len() == max_rows {
            return Err(too_many_rows(path, max_rows));
        }
        for (col, out) in [(0, &mut xs), (1, &mut zs)] {
            let cell = record.get(col).unwrap_or("").trim();
            out.push(crate::error::finite_cell(path, row, cols[col], cell, "m")?);
        }
        Ok(())
    })?;
    Ok((xs, zs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_files_may_pad_their_cells_with_spaces() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        std::fs::write(&path, " x , z \n 0 , 0.5\n0.25,  -0.5 \n\t0.5\t,0\n").unwrap();
        let road = RoadProfile::from_csv(&path).unwrap();
        assert_eq!((road.dx, road.z.clone()), (0.25, vec![0.5, -0.5, 0.0]));
        std::fs::write(&path, "x,z\n0,0\n0.25, 1e \n").unwrap();
        let err = RoadProfile::from_csv(&path).unwrap_err().to_string();
        assert!(err.contains("row 3") && err.contains("`1e`"), "{err}");
    }

    #[test]
    fn plain_rows_fall_back_to_the_csv_reader_for_anything_else() {
        let plain = "x,z\r\n0,0.5\r\n 0.25 ,-0.5\r\n0.5,1e-3";
        assert_eq!(
            plain_rows(plain.as_bytes(), usize::MAX).unwrap(),
            Some((vec![0.0, 0.25, 0.5], vec![0.5, -0.5, 1e-3]))
        );
        assert_eq!(
            plain_rows(&b"x,z"[..], usize::MAX).unwrap(),
            Some((vec![], vec![]))
        );
        // Quotes, tabs, blank lines, a third column, a bad number, another header: each
        // is left to the CSV reader, which reads or refuses the file as before.
        for text in [
            "x,z\n\"0\",0\n",
            "x,z\n\t0,0\n",
            "x,z\n0,0\n\n0.5,0\n",
            "x,z\n0,0,1\n",
            "x,z\n0,1e\n",
            "x,z\n0,inf\n",
            " x,z\n0,0\n",
        ] {
            assert_eq!(
                plain_rows(text.as_bytes(), usize::MAX).unwrap(),
                None,
                "{text:?}"
            );
        }
    }

    /// A reader that hands out at most `.1` bytes per read.
    struct Trickle<'a>(&'a [u8], usize);

    impl std::io::Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = self.1.min(buf.len()).min(self.0.len());
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_road_from_a_pipe_is_read_in_one_pass_whatever_its_form() {
        let dir = tempfile::tempdir().unwrap();
        for (i, text) in ["x,z\n0,0\n0.5,1\n", "x,z\n\"0\",0\n0.5,\"1\"\n"]
            .into_iter()
            .enumerate()
        {
            let fifo = dir.path().join(format!("road{i}"));
            let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
            // SAFETY: a valid NUL-terminated path.
            assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
            let writer = {
                let fifo = fifo.clone();
                std::thread::spawn(move || std::fs::write(fifo, text).unwrap())
            };
            let road = RoadProfile::from_csv(&fifo).unwrap();
            writer.join().unwrap();
            assert_eq!((road.dx, road.z), (0.5, vec![0.0, 1.0]), "{text:?}");
        }
    }

    #[test]
    fn both_readers_stop_past_the_row_limit() {
        let text = "x,z\n0,0\n1,0\n2,0\n3,0\n4,0\n";
        let (xs, _) = plain_rows(text.as_bytes(), 2).unwrap().unwrap();
        assert!(xs.len() > 2);
        let err = csv_rows(Path::new("r.csv"), text.as_bytes(), 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("more than 2 rows"), "{err}");
    }

    #[test]
    fn a_line_longer_than_a_chunk_is_left_to_the_csv_reader() {
        let text = format!("x,z\n0,0\n1,{}1\n", "0".repeat(1 << 19));
        assert_eq!(plain_rows(text.as_bytes(), usize::MAX).unwrap(), None);
        assert_eq!(plain_rows(&b""[..], usize::MAX).unwrap(), None);
        let read = csv_rows(Path::new("r.csv"), text.as_bytes(), usize::MAX).unwrap();
        assert_eq!(read, (vec![0.0, 1.0], vec![0.0, 1.0]));
    }

    proptest::proptest! {
        /// Where the plain reader reads a file, it reads what the CSV reader reads: plain
        /// rows in every form it accepts, and now and then one row in a form it refuses.
        #[test]
        fn plain_rows_agree_with_the_csv_reader(
            rows in proptest::collection::vec(
                (
                    proptest::sample::select(vec!["", " ", "  "]),
                    proptest::num::f64::NORMAL | proptest::num::f64::ZERO,
                    proptest::sample::select(vec![",", ", ", " ,"]),
                    proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL,
                    proptest::sample::select(vec!["\n", "\r\n"]),
                ),
                0..40,
            ),
            odd in proptest::option::of((
                proptest::num::usize::ANY,
                proptest::sample::select(vec!["\t", "\"", ",,", ";", "\n\n", "\r", "inf", "x"]),
            )),
        ) {
            let mut text = String::from("x,z\n");
            for (i, (pad, x, sep, z, end)) in rows.iter().enumerate() {
                let row = format!("{pad}{x}{sep}{z:e}{pad}{end}");
                text += &match odd {
                    Some((k, with)) if k % rows.len().max(1) == i => format!("{with}{row}"),
                    _ => row,
                };
            }
            let plain = plain_rows(text.as_bytes(), usize::MAX).unwrap();
            proptest::prop_assert_eq!(plain.is_some(), odd.is_none() || rows.is_empty());
            // Lines cut across reads are joined again.
            let trickled = plain_rows(Trickle(text.as_bytes(), 1 + rows.len() % 7), usize::MAX).unwrap();
            proptest::prop_assert_eq!(&trickled, &plain);
            if let Some(plain) = plain {
                let read = csv_rows(Path::new("r.csv"), text.as_bytes(), usize::MAX).expect("plain rows read");
                proptest::prop_assert_eq!(plain, read);
            }
        }
    }

    #[test]
    fn class_letters() {
        assert_eq!(iso8608_class_gd("C").unwrap(), 256e-6);
        assert!((iso8608_class_gd("h").unwrap() - 262144e-6).abs() < 1e-12);
        assert!(iso8608_class_gd("Z")
            .unwrap_err()
            .to_string()
            .contains("A–H"));
    }

    #[test]
    fn interpolation_is_linear_between_points() {
        let r = RoadProfile {
            dx: 0.5,
            z: vec![0.0, 1.0, 3.0],
        };
        assert_eq!(r.at(0.25), 0.5);
        assert_eq!(r.at(0.75), 2.0);
        assert_eq!(r.at(1.0), 3.0);
    }

    #[test]
    fn step_and_bump_shapes() {
        let step = RoadProfile::generate(
            &RoadSpec::Step {
                height: 0.1,
                x0: 1.0,
            },
            0,
            2.0,
            0.01,
        )
        .unwrap();
        assert_eq!(step.at(0.98), 0.0);
        assert_eq!(step.at(1.5), 0.1);
        let bump = RoadProfile::generate(
            &RoadSpec::Bump {
                height: 0.1,
                length: 2.0,
                x0: 1.0,
            },
            0,
            4.0,
            0.01,
        )
        .unwrap();
        assert!((bump.at(2.0) - 0.1).abs() < 1e-12);
        assert_eq!(bump.at(3.5), 0.0);
    }
}
