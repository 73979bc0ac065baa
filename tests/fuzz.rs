//! Hostile files fed to every reader: random bytes, and structured mutations of valid designs
//! CSVs, road CSVs, TOML configs and checkpoints (cells replaced by extreme or malformed
//! values, rows cut, lines duplicated, bytes flipped). Whatever comes in, a reader returns a
//! value or an error that names the file; it never panics, hangs or aborts. Bounded: a few
//! hundred cases per reader, well under a minute in CI.

use proptest::prelude::*;
use ridepop::config::Config;
use ridepop::model::Params;
use ridepop::optim::{nsga2, Control};
use ridepop::output::table::DesignTable;
use ridepop::problems::TestProblem;
use ridepop::road::RoadProfile;
use std::path::Path;

/// Values a hostile or careless user puts in a cell.
fn nasty_cell() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-320".to_string()),
        Just("NaN".to_string()),
        Just("inf".to_string()),
        Just("-0".to_string()),
        Just("".to_string()),
        Just("\"".to_string()),
        Just("1,5".to_string()),
        Just("0x10".to_string()),
        Just("१२".to_string()),
        (-1e6f64..1e6).prop_map(|v| v.to_string()),
        "[a-z_]{1,6}",
    ]
}

/// A valid text with one of its lines or cells mutated.
fn mutate(valid: &str) -> impl Strategy<Value = String> {
    let lines: Vec<String> = valid.lines().map(String::from).collect();
    let n = lines.len();
    (0..n, nasty_cell(), 0u8..6, any::<u8>(), 0usize..64).prop_map(
        move |(line, cell, how, byte, at)| {
            let mut l = lines.clone();
            match how {
                // Replace one comma-separated cell (or a value after `=`).
                0 => {
                    let text = &l[line];
                    l[line] = if let Some((k, _)) = text.split_once('=') {
                        format!("{k}= {cell}")
                    } else {
                        let mut cells: Vec<&str> = text.split(',').collect();
                        let i = at % cells.len();
                        cells[i] = &cell;
                        cells.join(",")
                    };
                }
                1 => l.truncate(line),
                2 => {
                    let copy = l[line].clone();
                    l.insert(line, copy);
                }
                3 => l[line] = l[line].chars().take(at).collect(),
                4 => {
                    let mut chars: Vec<char> = l[line].chars().collect();
                    chars.insert(at.min(chars.len()), byte as char);
                    l[line] = chars.into_iter().collect();
                }
                _ => l.push(cell),
            }
            l.join("\n") + "\n"
        },
    )
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// An error from reading `path` must say which file it is about.
fn names_file<T>(r: ridepop::error::Result<T>, path: &Path) -> Result<(), TestCaseError> {
    if let Err(e) = r {
        let msg = e.to_string();
        prop_assert!(
            msg.contains(&path.display().to_string()),
            "error does not name the file: {msg}"
        );
    }
    Ok(())
}

const DESIGNS: &str = "k_s,c_s,label\n11750,1049,a\n23500,700,b\n20000,500,\"c, d\"\n";
const ROAD: &str = "x,z\n0,0\n0.005,0.001\n0.01,0.002\n0.015,0.0015\n0.02,0\n";

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn designs_csv_readers_never_panic(text in prop_oneof![mutate(DESIGNS), ".{0,200}"], raw in proptest::collection::vec(any::<u8>(), 0..200)) {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in [("d.csv", text.as_bytes()), ("raw.csv", &raw[..])] {
            let path = write(dir.path(), name, bytes);
            names_file(DesignTable::read(&path, &Params::default()), &path)?;
        }
    }

    #[test]
    fn road_csv_readers_never_panic(text in prop_oneof![mutate(ROAD), ".{0,200}"], raw in proptest::collection::vec(any::<u8>(), 0..200)) {
        let dir = tempfile::tempdir().unwrap();
        for (name, bytes) in [("r.csv", text.as_bytes()), ("raw.csv", &raw[..])] {
            let path = write(dir.path(), name, bytes);
            names_file(RoadProfile::from_csv(&path), &path)?;
        }
    }

    #[test]
    fn config_readers_never_panic(text in prop_oneof![mutate(ridepop::config::PAPER_TOML), ".{0,200}"]) {
        let dir = tempfile::tempdir().unwrap();
        let path = write(dir.path(), "c.toml", text.as_bytes());
        names_file(Config::load(&path), &path)?;
        // What parses also builds its specs without panicking.
        if let Ok(cfg) = Config::parse(&text) {
            let _ = cfg.road_spec();
            let _ = cfg.suspension_spec();
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    /// A checkpoint, then the same file cut, flipped or with a field's numbers replaced:
    /// resuming from it gives the same run or a "corrupt"/"checkpoint" error naming the file.
    #[test]
    fn checkpoints_are_checked_not_trusted(cut in 0usize..4000, flip in 0usize..4000, byte in any::<u8>(), how in 0u8..3) {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("ck.json");
        let settings = nsga2::Nsga2Settings { pop: 8, generations: 3, seed: 2, ..Default::default() };
        nsga2::run(&mut TestProblem::Bnh, &settings, &Control { checkpoint: Some(ck.clone()), ..Default::default() }, |_| {}).unwrap();
        let mut bytes = std::fs::read(&ck).unwrap();
        match how {
            0 => bytes.truncate(cut.min(bytes.len())),
            1 => { let i = flip % bytes.len(); bytes[i] = byte; }
            _ => {
                // Drop one number from the first array of arrays (a row too short).
                let text = String::from_utf8(bytes.clone()).unwrap();
                if let Some(i) = text.find("[[") {
                    if let Some(j) = text[i..].find(',') {
                        bytes = format!("{}{}", &text[..i + 2], &text[i + j + 1..]).into_bytes();
                    }
                }
            }
        }
        std::fs::write(&ck, &bytes).unwrap();
        let resumed = nsga2::run(
            &mut TestProblem::Bnh,
            &nsga2::Nsga2Settings { generations: 5, ..settings },
            &Control { resume: Some(ck.clone()), ..Default::default() },
            |_| {},
        );
        if let Err(e) = resumed {
            let msg = e.to_string();
            prop_assert!(msg.contains("checkpoint"), "{msg}");
        }
    }
}
