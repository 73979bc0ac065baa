//! The library's error type. Every message says what was wrong, where (file, row, column,
//! key) and what would be valid, so the CLI can print it as it is. Also the two pieces every
//! CSV input reader shares because they make those located errors: the row loop and the
//! finite-number cell.

use std::path::PathBuf;

/// Everything the library can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("parameter `{name}` = {} is not valid: expected {valid}", number(*.value))]
    Param {
        name: String,
        value: f64,
        valid: String,
    },

    /// `hint`: "" or " (did you mean `k_s`?)".
    #[error("unknown parameter `{name}`{hint}: valid names are {valid}")]
    UnknownParam {
        name: String,
        hint: String,
        valid: String,
    },

    #[error("dt = {} s is unstable for RK4 with these parameters: the largest stable step is {max_stable:.3e} s (use --dt {suggest:.1e} or smaller)", number(*.dt), suggest = suggested_dt(*max_stable))]
    UnstableDt { dt: f64, max_stable: f64 },

    /// Several designs of a batch are unstable at `dt`; the error is about the least stable
    /// one, whose largest stable step `max_stable` suits all of those checked.
    #[error("dt = {} s is unstable for RK4 for {unstable} of the {checked} designs checked; this one is the least stable: its largest stable step is {max_stable:.3e} s (use --dt {suggest:.1e} or smaller, which suits all {checked})", number(*.dt), suggest = suggested_dt(*max_stable))]
    UnstableDesigns {
        dt: f64,
        max_stable: f64,
        unstable: usize,
        checked: usize,
    },

    /// A design of a batch was refused; `row` is 1-based. The inner error is part of the
    /// message (not a `source`), so chains do not print it twice.
    #[error("design {row}: {inner}")]
    Design { row: usize, inner: Box<Error> },

    #[error("config key `{key}` = {value} is not valid: expected {valid}")]
    Config {
        key: String,
        value: String,
        valid: String,
    },

    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },

    #[error("{path}, row {row}, column `{column}`: {message}")]
    Csv {
        path: PathBuf,
        row: usize,
        column: String,
        message: String,
    },

    #[error("road: {0}")]
    Road(String),

    #[error("{0}")]
    Invalid(String),

    #[error("GPU: {0}")]
    Gpu(String),

    #[error("no usable GPU adapter: {0}")]
    NoGpu(String),

    /// A stop was asked for (a signal) before the batch's remaining runs started.
    #[error("stopped before the batch's remaining runs")]
    Stopped,
}

impl Error {
    /// This config error in the caller's terms, where the caller set its key under another
    /// name: each entry of `given` is a config key, that name as it leads the value (a CLI
    /// flag `"--dt "` or a Python keyword `"dt = "`), and whether the caller set it. `None`
    /// for any other error, or a key the caller did not set.
    pub fn as_given(&self, given: &[(&str, &str, bool)]) -> Option<String> {
        let Error::Config { key, value, valid } = self else {
            return None;
        };
        let (_, name, _) = given.iter().find(|(k, _, set)| *set && k == key)?;
        Some(format!("{name}{value} is not valid: expected {valid}"))
    }

    /// The inner error of a one-design batch, where "design 1" would only be noise.
    pub fn without_design(self) -> Self {
        match self {
            Error::Design { inner, .. } => *inner,
            other => other,
        }
    }

    /// Attaches the design row (0-based in the batch, reported 1-based as in a CSV body).
    pub fn in_design(self, index: usize) -> Self {
        Error::Design {
            row: index + 1,
            inner: Box::new(self),
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Whether an input or output path is `-`: standard input for an input file (`--designs -`,
/// `--road-file -`), standard output for an output.
pub fn is_standard_stream(path: &std::path::Path) -> bool {
    path.as_os_str() == "-"
}

/// Opens an input file for reading; `-` is standard input.
pub fn open_input(path: &std::path::Path) -> std::io::Result<std::fs::File> {
    if is_standard_stream(path) {
        standard_stream(Stream::Input)
    } else {
        std::fs::File::open(path)
    }
}

/// A standard stream.
#[derive(Clone, Copy)]
pub enum Stream {
    Input,
    Output,
}

/// A standard stream as a file of its own (a duplicate of its descriptor): reading or
/// writing it is reading or writing the stream, and dropping it leaves the stream open.
pub fn standard_stream(stream: Stream) -> std::io::Result<std::fs::File> {
    #[cfg(unix)]
    {
        use std::os::fd::AsFd;
        let fd = match stream {
            Stream::Input => std::io::stdin().as_fd().try_clone_to_owned()?,
            Stream::Output => std::io::stdout().as_fd().try_clone_to_owned()?,
        };
        Ok(std::fs::File::from(fd))
    }
    #[cfg(not(unix))]
    {
        let _ = stream;
        Err(std::io::Error::other(
            "`-` names a standard stream only on Unix: give a file name",
        ))
    }
}

/// Levenshtein distance between `a` and `b` (insertions, deletions and substitutions of
/// characters).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitute = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitute.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

/// "did you mean `a`?" or "did you mean `a`, `b` or `c`?" for the names `near` (None when it
/// is empty).
pub fn did_you_mean(near: &[&str]) -> Option<String> {
    let quoted: Vec<String> = near.iter().map(|n| format!("`{n}`")).collect();
    match quoted.as_slice() {
        [] => None,
        [one] => Some(format!("did you mean {one}?")),
        [init @ .., last] => Some(format!("did you mean {} or {last}?", init.join(", "))),
    }
}

/// Reads the data rows of a CSV input file, calling `each(row, record)` for each with `row`
/// as the file numbers it (the header is row 1), all into one reused record. Cells come as
/// written: `csv::Trim` would copy every record to trim it, so callers trim the cells they
/// read. A read error names its row.
pub fn for_each_csv_row<R: std::io::Read>(
    reader: &mut csv::Reader<R>,
    path: &std::path::Path,
    mut each: impl FnMut(usize, &csv::StringRecord) -> Result<()>,
) -> Result<()> {
    let mut record = csv::StringRecord::new();
    let mut row = 1;
    loop {
        row += 1;
        let more = reader.read_record(&mut record).map_err(|e| Error::File {
            path: path.to_path_buf(),
            message: format!("row {row}: {e}"),
        })?;
        if !more {
            return Ok(());
        }
        each(row, &record)?;
    }
}

/// A CSV cell read as a finite number, or the error that names the file, the 1-based row,
/// the column and what the cell should hold (its `unit`).
pub fn finite_cell(
    path: &std::path::Path,
    row: usize,
    column: &str,
    cell: &str,
    unit: &str,
) -> Result<f64> {
    cell.parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .ok_or_else(|| Error::Csv {
            path: path.to_path_buf(),
            row,
            column: column.into(),
            message: format!(
                "`{cell}` is not a finite number ({unit}){}",
                number_hint(cell)
            ),
        })
}

/// What a spreadsheet's way of writing a number needs changed, when that is why `cell` did
/// not parse: thousands separators or a decimal comma.
fn number_hint(cell: &str) -> &'static str {
    let digits_or = |extra: char| {
        cell.chars()
            .all(|c| c.is_ascii_digit() || c == extra || "+-.eE".contains(c))
    };
    if cell.contains(',') && digits_or(',') {
        if cell.contains('.') || cell.matches(',').count() > 1 {
            "; write it without thousands separators (23500, not 23,500)"
        } else {
            "; write it with a decimal point and no thousands separators (0.5, not 0,5; 23500, not 23,500)"
        }
    } else if cell.contains(' ') && digits_or(' ') {
        "; write it without spaces (23500, not 23 500)"
    } else {
        ""
    }
}

/// The step (s) to suggest where `max_stable` (s) is the largest stable one: 10 % below it,
/// since at the bound itself the step no longer damps the fastest mode at all.
pub fn suggested_dt(max_stable: f64) -> f64 {
    0.9 * max_stable
}

/// `n` and its noun, singular for one ("1 row", "2 rows"): the counts of messages.
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// A number as a person reads it in a message: plain where that is short (`0.0005`,
/// `23500`), in exponent form where plain would be long (`1e150`, `5e-324`).
pub fn number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_count_of_one_is_singular() {
        assert_eq!(super::count(1, "row"), "1 row");
        assert_eq!(super::count(0, "row"), "0 rows");
        assert_eq!(super::count(3, "front member"), "3 front members");
    }
}
