//! Helpers shared by the readers' tests: the committed fixtures and their CSV twins.
#![allow(dead_code)] // each test file uses its own subset

use std::path::{Path, PathBuf};

/// A fixture of `format` (its directory under tests/data/rig).
pub fn rig_fixture(format: &str, name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/rig")
        .join(format)
        .join(name)
}

/// A CSV twin at `path`: the column names after `time_s`, and those columns.
pub fn read_twin(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .skip(1)
        .map(String::from)
        .collect();
    let mut columns = vec![Vec::new(); names.len()];
    for line in lines {
        for (column, cell) in columns.iter_mut().zip(line.split(',').skip(1)) {
            column.push(cell.parse::<f64>().unwrap());
        }
    }
    (names, columns)
}
