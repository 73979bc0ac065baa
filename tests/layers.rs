//! The one-way layering rule of docs/ARCHITECTURE.md, checked by scanning the sources:
//! cli → config → studies / optim / problems / output → eval → model / road / weighting /
//! metrics (→ error, atomic, fingerprint). Only `src/cli/` and `src/main.rs` may know clap or print; every other
//! module uses only modules of its own layer or below.

use std::path::{Path, PathBuf};

/// Layer of each top-level module of the crate: a module may use its own layer and lower ones.
fn layer(module: &str) -> Option<u8> {
    Some(match module {
        "error" | "atomic" | "fingerprint" => 0,
        "model" | "road" | "weighting" | "metrics" | "equations" => 1,
        "eval" => 2,
        "studies" | "optim" | "problems" | "output" => 3,
        "config" => 4,
        "cli" => 5,
        _ => return None,
    })
}

/// What one source file breaks of the rule, as readable lines.
fn violations(module: &str, text: &str) -> Vec<String> {
    let own = layer(module).unwrap_or_else(|| panic!("module `{module}` has no layer: add it"));
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        if own < 5 {
            for banned in ["clap", "println!", "print!", "eprintln!", "eprint!", "dbg!"] {
                if code
                    .match_indices(banned)
                    .any(|(i, _)| !code[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_'))
                {
                    out.push(format!("line {}: `{banned}` below the CLI", n + 1));
                }
            }
        }
        for (i, _) in code.match_indices("crate::") {
            let used: String = code[i + 7..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            match layer(&used) {
                Some(l) if l > own => out.push(format!(
                    "line {}: `{module}` (layer {own}) uses `crate::{used}` (layer {l})",
                    n + 1
                )),
                Some(_) => {}
                None => out.push(format!("line {}: unknown module `crate::{used}`", n + 1)),
            }
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn every_dependency_points_down_and_only_the_cli_prints() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(files.len() > 20, "found only {} source files", files.len());
    let mut problems = Vec::new();
    for path in files {
        let rel = path.strip_prefix(&src).unwrap();
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        if module == "main" || module == "lib" {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for v in violations(&module, &text) {
            problems.push(format!("src/{}: {v}", rel.display()));
        }
    }
    assert!(
        problems.is_empty(),
        "layering broken:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_scan_catches_what_it_should() {
    assert!(violations("eval", "use crate::optim::Front;").len() == 1);
    assert!(violations("model", "    eprintln!(\"x\");").len() == 1);
    assert!(violations("optim", "#[derive(clap::ValueEnum)]").len() == 1);
    assert!(violations("config", "use crate::cli::args;").len() == 1);
    assert!(violations("cli", "println!(\"{}\", crate::config::PAPER_TOML);").is_empty());
    assert!(violations("optim", "use crate::eval::Batch; // clap in a comment").is_empty());
    assert!(violations("studies", "let reprint!(x);").is_empty());
}
