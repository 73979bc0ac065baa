//! CSV files of designs and metric rows (SPEC §9): reading a designs CSV (parameter columns
//! set the design, other columns are carried through) and writing metric rows with floats
//! that round-trip.

use crate::error::{did_you_mean, edit_distance, finite_cell, for_each_csv_row, Error, Result};
use crate::eval::Scenario;
use crate::metrics::{Metrics, METRIC_NAMES};
use crate::model::{param_index, Params, PARAM_NAMES};
use std::io::Write;
use std::path::Path;

/// Designs read from a CSV: the original header and cells (carried to the output), and the
/// parameter sets they describe.
#[derive(Clone, Debug, Default)]
pub struct DesignTable {
    pub header: Vec<String>,
    /// Each row's cells, trimmed, as one record (one buffer a row, not a string a cell: a
    /// million-design file is 25 million cells).
    pub cells: Vec<csv::StringRecord>,
    pub designs: Vec<Params>,
}

/// A column name that looks like a parameter (`m_…`, `k_…`, `c_…`) but is none: almost
/// certainly a typo, so it is refused rather than carried through.
fn looks_like_parameter(name: &str) -> bool {
    let mut parts = name.splitn(2, '_');
    matches!(parts.next(), Some("m" | "k" | "c"))
        && parts
            .next()
            .is_some_and(|rest| !rest.is_empty() && rest.chars().all(|c| c.is_ascii_lowercase()))
}

/// The parameters `name` may have meant: the one it names in another case (`K_S`), else every
/// one a single edit away (`k_ss` and `ks` for `k_s`; `k_x` for `k_t`, `k_s`, `k_f`, `k_c`
/// and `k_h`).
pub fn near_parameters(name: &str) -> Vec<&'static str> {
    let lower = name.to_ascii_lowercase();
    if let Some(p) = PARAM_NAMES.iter().find(|p| lower == **p) {
        return vec![p];
    }
    PARAM_NAMES
        .iter()
        .copied()
        .filter(|p| lower.len() >= 3 && edit_distance(&lower, p) <= 1)
        .collect()
}

/// The error for `name`, not a parameter, shown as `shown` (`model.k_q`): the near names, if
/// any, and the valid ones.
pub fn unknown_parameter(shown: String, name: &str) -> Error {
    Error::UnknownParam {
        name: shown,
        hint: did_you_mean(&near_parameters(name)).map_or(String::new(), |h| format!(" ({h})")),
        valid: PARAM_NAMES.join(", "),
    }
}

/// What a designs column named `name` is: a parameter (its index), a column carried
/// through (`None`), or a refused typo of a parameter name (the message says which).
pub fn parameter_column(name: &str) -> std::result::Result<Option<usize>, String> {
    if let Some(i) = param_index(name) {
        return Ok(Some(i));
    }
    if let Some(hint) = did_you_mean(&near_parameters(name)) {
        return Err(format!(
            "unknown parameter; {hint} (parameter names are lower case: {})",
            PARAM_NAMES.join(", ")
        ));
    }
    if looks_like_parameter(name) {
        return Err(format!(
            "unknown parameter; valid names are {} (columns not shaped like a parameter name are carried through unchanged)",
            PARAM_NAMES.join(", ")
        ));
    }
    Ok(None)
}

/// A CSV input file (`-`: standard input) and its header, each name trimmed. The data cells
/// are trimmed by the callers that read them (see `for_each_csv_row`). `what` names the
/// file's content in the error when it cannot be opened.
fn open_with_header(path: &Path, what: &str) -> Result<(csv::Reader<std::fs::File>, Vec<String>)> {
    let file_err = |message: String| Error::File {
        path: path.to_path_buf(),
        message,
    };
    let file =
        crate::error::open_input(path).map_err(|e| file_err(format!("cannot read {what}: {e}")))?;
    let mut reader = csv::ReaderBuilder::new().from_reader(file);
    let header = reader
        .headers()
        .map_err(|e| file_err(format!("cannot read header: {e}")))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect::<Vec<_>>();
    if header.is_empty() {
        return Err(file_err(format!(
            "the file is empty: expected {what} as CSV, a header of parameter names (e.g. \
             `k_s,c_s,k_c,c_c`) and one row per design"
        )));
    }
    Ok((reader, header))
}

impl DesignTable {
    /// One design per row from `base` with the row's parameter columns applied.
    pub fn read(path: &Path, base: &Params) -> Result<Self> {
        let file_err = |message: String| Error::File {
            path: path.to_path_buf(),
            message,
        };
        let (mut reader, header) = open_with_header(path, "designs")?;
        let mut param_cols = Vec::new();
        for (col, name) in header.iter().enumerate() {
            match parameter_column(name) {
                Ok(Some(i)) => {
                    if param_cols.iter().any(|(_, j)| *j == i) {
                        return Err(file_err(format!("column `{name}` appears twice")));
                    }
                    param_cols.push((col, i));
                }
                Ok(None) => {}
                Err(message) => {
                    return Err(Error::Csv {
                        path: path.to_path_buf(),
                        row: 1,
                        column: name.clone(),
                        message,
                    })
                }
            }
        }
        if param_cols.is_empty() {
            // A spreadsheet's export with another separator reads as one column `k_s;c_s`.
            let separator = match &header[..] {
                [only] => [';', '\t'].into_iter().find(|&c| only.contains(c)),
                _ => None,
            };
            let hint = separator.map_or(String::new(), |c| {
                format!(
                    " (the header is one column, `{}`: the file looks {}-separated, and ridepop \
                     reads comma-separated CSV)",
                    header[0].escape_debug(),
                    if c == ';' { "semicolon" } else { "tab" }
                )
            });
            return Err(file_err(format!(
                "no column is a parameter, so every row would be the same design: name columns after parameters ({}){hint}",
                PARAM_NAMES.join(", ")
            )));
        }
        let mut table = Self {
            header: header.clone(),
            ..Default::default()
        };
        for_each_csv_row(&mut reader, path, |row, record| {
            let mut design = *base;
            for &(col, pi) in &param_cols {
                let cell = record.get(col).unwrap_or("").trim();
                let unit = crate::model::PARAM_UNITS[pi];
                design.set(pi, finite_cell(path, row, &header[col], cell, unit)?);
            }
            design.validate().map_err(|e| {
                // Name the column of the refused parameter where it is one of this file's
                // (a value from the config is named by the message itself).
                let column = match &e {
                    Error::Param { name, .. } if header.iter().any(|h| h == name) => name.clone(),
                    Error::Param { name, .. } => format!("{name} (from the config)"),
                    _ => "(design)".into(),
                };
                Error::Csv {
                    path: path.to_path_buf(),
                    row,
                    column,
                    message: e.to_string(),
                }
            })?;
            // Trimmed into one record sized exactly (`collect` over-allocates: 134 against
            // 117 MB for 100 000 designs; `StringRecord::trim` on a clone copies it twice).
            let mut cells = csv::StringRecord::with_capacity(record.as_slice().len(), record.len());
            for cell in record {
                cells.push_field(cell.trim());
            }
            table.cells.push(cells);
            table.designs.push(design);
            Ok(())
        })?;
        if table.designs.is_empty() {
            return Err(file_err("no design rows below the header".into()));
        }
        Ok(table)
    }

    /// A table of plain designs whose columns are the named parameters.
    pub fn from_designs(columns: &[usize], designs: Vec<Params>) -> Self {
        let header = columns
            .iter()
            .map(|&i| PARAM_NAMES[i].to_string())
            .collect();
        let cells = designs
            .iter()
            .map(|d| columns.iter().map(|&i| d.get(i).to_string()).collect())
            .collect();
        Self {
            header,
            cells,
            designs,
        }
    }
}

/// The designs an optimisation starts from (`--initial`): one per data row, a value per
/// variable from the column of its name (in that variable's unit), inside the variable's
/// bounds `lo..=hi`. Other columns are ignored, so a front written by `--out` reads as it
/// is. With `parameters` (the variables are model parameters), a column naming a parameter
/// that is no variable is refused, since its values would be lost, and so is a near miss of
/// a parameter name. More than `most` rows (the population) are refused at the first one
/// over.
pub fn read_initial(
    path: &Path,
    names: &[&str],
    (lo, hi): (&[f64], &[f64]),
    most: usize,
    parameters: bool,
) -> Result<Vec<Vec<f64>>> {
    let file_err = |message: String| Error::File {
        path: path.to_path_buf(),
        message,
    };
    let csv_err = |row: usize, column: &str, message: String| Error::Csv {
        path: path.to_path_buf(),
        row,
        column: column.to_string(),
        message,
    };
    let listed = names.join(", ");
    let (mut reader, header) = open_with_header(path, "the initial designs")?;
    if parameters {
        for name in &header {
            match parameter_column(name) {
                Err(message) => return Err(csv_err(1, name, message)),
                Ok(Some(_)) if !names.contains(&name.as_str()) => {
                    return Err(csv_err(
                        1,
                        name,
                        format!(
                            "a parameter, but not one of this optimisation's variables \
                             ({listed}), so its values would be lost: remove the column, or \
                             make it a variable in [optimize]"
                        ),
                    ))
                }
                Ok(_) => {}
            }
        }
    }
    let mut columns = Vec::with_capacity(names.len());
    for name in names {
        let mut found = header.iter().enumerate().filter(|(_, h)| h == name);
        match (found.next(), found.next()) {
            (Some((col, _)), None) => columns.push(col),
            (Some(_), Some(_)) => return Err(file_err(format!("column `{name}` appears twice"))),
            (None, _) => {
                return Err(file_err(format!(
                    "no column `{name}`: the initial designs need a column for each variable \
                     ({listed}); other columns are ignored"
                )))
            }
        }
    }
    let mut designs: Vec<Vec<f64>> = Vec::new();
    for_each_csv_row(&mut reader, path, |row, record| {
        if designs.len() == most {
            return Err(file_err(format!(
                "row {row} is one design more than the population of {most}: give at most \
                 {most}, or a larger population"
            )));
        }
        let mut x = Vec::with_capacity(names.len());
        for (k, &col) in columns.iter().enumerate() {
            let cell = record.get(col).unwrap_or("").trim();
            let v = finite_cell(path, row, names[k], cell, "a value of this variable")?;
            if !(lo[k]..=hi[k]).contains(&v) {
                return Err(csv_err(
                    row,
                    names[k],
                    format!(
                        "{v} is not inside the variable's bounds [{}, {}]",
                        lo[k], hi[k]
                    ),
                ));
            }
            x.push(v);
        }
        designs.push(x);
        Ok(())
    })?;
    if designs.is_empty() {
        return Err(file_err("no design rows below the header".into()));
    }
    Ok(designs)
}

/// The metrics CSV header after the design's columns.
pub fn metrics_header() -> Vec<String> {
    let mut h = vec!["speed_kmh".to_string(), "road_seed".to_string()];
    h.extend(METRIC_NAMES.iter().map(|s| s.to_string()));
    h.push("violation".into());
    h.push("feasible".into());
    h
}

/// Writes the metric cells of one row (scenario, metrics, violation, feasible) as fields of
/// the current record, formatted on the stack (no allocation per cell).
fn write_metrics_cells<W: Write>(
    w: &mut csv::Writer<W>,
    scenario: &Scenario,
    m: &Metrics,
) -> csv::Result<()> {
    let mut number = ryu::Buffer::new();
    w.write_field(shortest(&mut number, scenario.speed_kmh))?;
    w.write_field(itoa::Buffer::new().format(scenario.road_seed))?;
    for &v in m.values.iter().chain([&m.violation]) {
        w.write_field(shortest(&mut number, v))?;
    }
    w.write_field(if m.feasible { "true" } else { "false" })
}

/// `v` in the fewest digits that read back as `v` (SPEC §9), by `ryu`, which takes about a
/// third of the time of `Display` (metrics are most of an output table's cells). Whole
/// numbers drop ryu's `.0` (`0`, not `0.0`), as `Display` writes them; below 1e-5 and from
/// 1e16 on, ryu writes an exponent (`1.5e-6`) where `Display` writes every zero.
fn shortest(buf: &mut ryu::Buffer, v: f64) -> &str {
    let text = buf.format(v);
    text.strip_suffix(".0").unwrap_or(text)
}

/// Writes one row per design × scenario (design-major, as the evaluator returns them).
pub fn write_metrics(
    out: impl Write,
    table: &DesignTable,
    scenarios: &[Scenario],
    rows: &[Metrics],
) -> Result<()> {
    let all = 0..table.cells.len() * scenarios.len();
    write_metrics_rows(out, table, scenarios, rows, 0, all)
}

/// The header and the output rows `range` (design-major row indices of the whole table),
/// where `rows` holds the metrics of designs `first_design..` only (a shard's part).
pub fn write_metrics_rows(
    out: impl Write,
    table: &DesignTable,
    scenarios: &[Scenario],
    rows: &[Metrics],
    first_design: usize,
    range: std::ops::Range<usize>,
) -> Result<()> {
    use rayon::prelude::*;
    let io = |e: csv::Error| Error::Invalid(format!("cannot write metrics: {e}"));
    let mut w = csv::Writer::from_writer(out);
    let mut header = table.header.clone();
    header.extend(metrics_header());
    w.write_record(&header).map_err(io)?;
    let mut out = w.into_inner().map_err(|e| io(e.into_error().into()))?;
    let n = scenarios.len();
    // Rows formatted in blocks on every core (most of the time is number formatting), then
    // written in order: the same bytes as one writer row by row. A few blocks per core are
    // held at a time, so memory stays bounded however many rows there are.
    let format = |start: usize| -> std::result::Result<Vec<u8>, csv::Error> {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in start..(start + FORMAT_BLOCK).min(range.end) {
            let (d, s) = (r / n, r % n);
            for cell in &table.cells[d] {
                w.write_field(cell)?;
            }
            write_metrics_cells(&mut w, &scenarios[s], &rows[(d - first_design) * n + s])?;
            w.write_record(None::<&[u8]>)?;
        }
        w.into_inner().map_err(|e| e.into_error().into())
    };
    let starts: Vec<usize> = range.clone().step_by(FORMAT_BLOCK).collect();
    for group in starts.chunks(4 * rayon::current_num_threads()) {
        let blocks: Vec<Vec<u8>> = group
            .par_iter()
            .map(|&start| format(start))
            .collect::<std::result::Result<_, _>>()
            .map_err(io)?;
        for block in blocks {
            out.write_all(&block).map_err(|e| io(e.into()))?;
        }
    }
    out.flush().map_err(|e| io(e.into()))
}

/// Rows a thread formats at a time in [`write_metrics_rows`].
const FORMAT_BLOCK: usize = 256;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelt_parameter_gets_every_name_it_is_near() {
        assert_eq!(near_parameters("K_S"), ["k_s"]);
        assert_eq!(near_parameters("k_ss"), ["k_s"]);
        assert_eq!(near_parameters("k_x"), ["k_t", "k_s", "k_f", "k_c", "k_h"]);
        assert!(near_parameters("speed").is_empty());
        assert_eq!(did_you_mean(&["k_s"]).unwrap(), "did you mean `k_s`?");
        assert_eq!(
            did_you_mean(&["k_t", "k_s", "k_f"]).unwrap(),
            "did you mean `k_t`, `k_s` or `k_f`?"
        );
        assert!(did_you_mean(&[]).is_none());
        let e = unknown_parameter("model.K_S".into(), "K_S").to_string();
        assert!(
            e.starts_with("unknown parameter `model.K_S` (did you mean `k_s`?): valid"),
            "{e}"
        );
    }

    #[test]
    fn design_files_may_pad_their_cells_with_spaces() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.csv");
        std::fs::write(&path, " k_s , label \n 12000 , front left \n").unwrap();
        let base = Params::default();
        let table = DesignTable::read(&path, &base).unwrap();
        assert_eq!(table.header, vec!["k_s", "label"]);
        assert_eq!(table.cells.len(), 1);
        assert_eq!(
            table.cells[0].iter().collect::<Vec<_>>(),
            vec!["12000", "front left"]
        );
        assert_eq!(table.designs[0].get(crate::model::p::K_S), 12000.0);
    }

    #[test]
    fn typo_columns_are_refused_and_others_carried() {
        assert!(looks_like_parameter("k_ss"));
        assert!(looks_like_parameter("c_x"));
        assert!(!looks_like_parameter("label"));
        assert!(!looks_like_parameter("k1"));
        assert!(!looks_like_parameter("case_2"));
    }
}
