//! Printed tables in the three formats a user can ask for with `--format`: CSV, JSON (an
//! array of objects keyed by column) and markdown.

use serde_json::{Map, Value};

/// Table output format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Format {
    Csv,
    Json,
    #[default]
    Markdown,
}

/// A titled table of text cells.
#[derive(Clone, Debug, Default)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn new(title: impl Into<String>, header: &[&str]) -> Self {
        Self {
            title: title.into(),
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub fn push(&mut self, row: Vec<String>) {
        self.rows.push(row);
    }

    /// Renders the table; markdown keeps the title as a heading line.
    pub fn render(&self, format: Format) -> String {
        match format {
            Format::Markdown => {
                let mut s = String::new();
                if !self.title.is_empty() {
                    s.push_str(&format!("{}\n\n", self.title));
                }
                let row = |cells: &[String]| {
                    let cells: Vec<String> = cells.iter().map(|c| markdown_cell(c)).collect();
                    format!("| {} |\n", cells.join(" | "))
                };
                s.push_str(&row(&self.header));
                s.push_str(&format!("|{}\n", "---|".repeat(self.header.len())));
                for r in &self.rows {
                    s.push_str(&row(r));
                }
                s
            }
            Format::Csv => {
                let mut w = csv::Writer::from_writer(Vec::new());
                let _ = w.write_record(&self.header);
                for r in &self.rows {
                    let _ = w.write_record(r);
                }
                String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
            }
            Format::Json => {
                let rows: Vec<Value> = self
                    .rows
                    .iter()
                    .map(|r| {
                        let mut m = Map::new();
                        for (k, v) in self.header.iter().zip(r) {
                            // Numbers stay numbers where they parse as finite ones.
                            let value = v
                                .parse::<f64>()
                                .ok()
                                .filter(|x| x.is_finite())
                                .and_then(serde_json::Number::from_f64)
                                .map_or(Value::String(v.clone()), Value::Number);
                            m.insert(k.clone(), value);
                        }
                        Value::Object(m)
                    })
                    .collect();
                serde_json::to_string_pretty(&rows).unwrap_or_default() + "\n"
            }
        }
    }
}

/// A cell as markdown table text: a `|` (a design's carried-through label may hold one)
/// would end the cell and a line break the row, so they become `\|` and `<br>`.
fn markdown_cell(cell: &str) -> String {
    cell.replace('|', "\\|")
        .replace("\r\n", "<br>")
        .replace(['\n', '\r'], "<br>")
}

/// Several tables as one document: markdown and CSV one after another (CSV titles as `#`
/// comment lines), JSON as one object keyed by title.
pub fn render_all(tables: &[Table], format: Format) -> String {
    match format {
        Format::Markdown => tables
            .iter()
            .map(|t| t.render(format))
            .collect::<Vec<_>>()
            .join("\n"),
        Format::Csv => tables
            .iter()
            .map(|t| format!("# {}\n{}", t.title, t.render(format)))
            .collect::<Vec<_>>()
            .join("\n"),
        Format::Json => {
            let mut m = Map::new();
            for t in tables {
                let rows: Value =
                    serde_json::from_str(&t.render(Format::Json)).unwrap_or(Value::Null);
                m.insert(t.title.clone(), rows);
            }
            serde_json::to_string_pretty(&Value::Object(m)).unwrap_or_default() + "\n"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_three_formats() {
        let mut t = Table::new("T", &["speed_kmh", "comfort"]);
        t.push(vec!["80".into(), "a little uncomfortable".into()]);
        assert_eq!(
            t.render(Format::Csv),
            "speed_kmh,comfort\n80,a little uncomfortable\n"
        );
        assert!(t
            .render(Format::Markdown)
            .contains("| 80 | a little uncomfortable |"));
        let json: Value = serde_json::from_str(&t.render(Format::Json)).unwrap();
        assert_eq!(json[0]["speed_kmh"], 80.0);
        assert_eq!(json[0]["comfort"], "a little uncomfortable");
    }

    #[test]
    fn a_markdown_cell_keeps_its_row_whole() {
        let mut t = Table::new("", &["design", "a|b"]);
        t.push(vec!["label=x|y".into(), "two\r\nlines\nhere".into()]);
        assert_eq!(
            t.render(Format::Markdown),
            "| design | a\\|b |\n|---|---|\n| label=x\\|y | two<br>lines<br>here |\n"
        );
    }
}
