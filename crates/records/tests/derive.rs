//! Derived channels against numpy and scipy (tests/data/derive, written by generate.py
//! there), independence of batch boundaries, selection, the end rules and the parser's
//! errors.

use miso_records::derive::{definition, nonlinear_terms, DeriveError, Derived};
use miso_records::CsvStream;
use miso_records::{ErrorKind, Piece, ReadError, RecordInfo, RecordSource, Source};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/derive")
        .join(name)
}

/// Names and columns of a CSV written by generate.py (names may be double-quoted).
fn read_table(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|n| n.trim_matches('"').to_string())
        .collect();
    let mut columns = vec![Vec::new(); names.len()];
    for line in lines {
        for (column, cell) in columns.iter_mut().zip(line.split(',')) {
            column.push(cell.parse::<f64>().unwrap());
        }
    }
    (names, columns)
}

/// The definitions of expressions.txt with their tolerances in ulp.
fn expressions() -> Vec<(u64, String)> {
    std::fs::read_to_string(fixture("expressions.txt"))
        .unwrap()
        .lines()
        .map(|line| {
            let (ulps, definition) = line.split_once('\t').unwrap();
            (ulps.parse().unwrap(), definition.to_string())
        })
        .collect()
}

/// The nonlinear shorthand the reference holds, as definitions.
const SHORTHAND: &str = "x:square,x:cube,x:abs-square";

fn all_definitions() -> Vec<String> {
    let mut definitions: Vec<String> = expressions().into_iter().map(|(_, d)| d).collect();
    for (name, expression) in nonlinear_terms(SHORTHAND).unwrap() {
        definitions.push(definition(&name, &expression));
    }
    definitions
}

/// Every column of `record` read to the end, and the lines.
fn read_all(record: &mut dyn RecordSource) -> Result<(Vec<Vec<f64>>, Vec<u64>), ReadError> {
    let columns = record.info().names.len();
    let mut out = vec![Vec::new(); columns];
    let mut lines = Vec::new();
    while let Some(pieces) = record.next_batch()? {
        for piece in pieces {
            assert!(piece.rows() > 0, "an empty piece was handed out");
            for (column, values) in out.iter_mut().zip(&piece.columns) {
                column.extend_from_slice(values);
            }
            lines.extend_from_slice(&piece.lines);
        }
    }
    assert!(record.next_batch()?.is_none(), "the end stays the end");
    Ok((out, lines))
}

/// Distance in units in the last place (same sign assumed; ±0 are 0 apart).
fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    if a.is_sign_negative() != b.is_sign_negative() {
        return u64::MAX;
    }
    a.to_bits().abs_diff(b.to_bits())
}

#[test]
fn derived_channels_equal_numpy() {
    let stream = CsvStream::open(&fixture("input.csv")).unwrap();
    let source_names = stream.names().to_vec();
    let definitions = all_definitions();
    let mut derived = Derived::new(Box::new(stream), &definitions, Some(500.0)).unwrap();
    assert_eq!(derived.delay(), 2);
    let names = derived.info().names;
    assert_eq!(names[..source_names.len()], source_names[..]);
    let (columns, lines) = read_all(&mut derived).unwrap();
    assert_eq!(derived.info().rows, 1000);
    // CSV lines: the header is line 1.
    assert_eq!(lines, (2..1002).collect::<Vec<u64>>());

    // The source's columns pass through unchanged.
    let (input_names, input) = read_table("input.csv");
    assert_eq!(input_names, source_names);
    for (c, values) in input.iter().enumerate() {
        assert_eq!(&columns[c], values, "{}", input_names[c]);
    }

    let (reference_names, reference) = read_table("reference.csv");
    let mut tolerance: Vec<u64> = expressions().into_iter().map(|(u, _)| u).collect();
    tolerance.extend([0, 4, 0]); // x_square, x_cube (pow against products), x_abs_square
    let derived_names = derived.derived_names();
    assert_eq!(derived_names.len(), tolerance.len());
    let mut worst = 0;
    for (j, name) in derived_names.iter().enumerate() {
        let r = reference_names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no reference for {name}"));
        let got = &columns[source_names.len() + j];
        assert_eq!(got.len(), 1000, "{name}");
        for (k, (&a, &b)) in got.iter().zip(&reference[r]).enumerate() {
            let distance = ulps(a, b);
            assert!(
                distance <= tolerance[j],
                "{name}[{k}]: {a:e} against numpy {b:e} ({distance} ulp)"
            );
            if tolerance[j] > 0 {
                worst = worst.max(distance);
            }
        }
    }
    // The tolerated columns do differ from numpy's pow somewhere, and by little.
    assert!((1..=2).contains(&worst), "worst {worst} ulp");
}

/// A record held in memory, handed out in batches of the given sizes (cycled), each batch
/// cut into `pieces` pieces where it can be; lines are 0-based sample indices. Columns not
/// selected are left empty; the last selection is recorded.
struct Fake {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    sizes: Vec<usize>,
    pieces: usize,
    next: usize,
    batch: usize,
    out: Vec<Piece>,
    selected: Option<Vec<usize>>,
    seen: Arc<Mutex<Option<Vec<usize>>>>,
}

impl Fake {
    fn new(names: &[&str], columns: Vec<Vec<f64>>, sizes: &[usize], pieces: usize) -> Self {
        Fake {
            names: names.iter().map(|n| n.to_string()).collect(),
            columns,
            sizes: sizes.to_vec(),
            pieces,
            next: 0,
            batch: 0,
            out: Vec::new(),
            selected: None,
            seen: Arc::new(Mutex::new(None)),
        }
    }
}

impl RecordSource for Fake {
    fn info(&self) -> RecordInfo {
        RecordInfo {
            source: Source::new(Path::new("fake")),
            names: self.names.clone(),
            rows: self.next,
        }
    }

    fn select(&mut self, columns: &[usize]) -> miso_records::Result<()> {
        self.selected = Some(columns.to_vec());
        *self.seen.lock().unwrap() = Some(columns.to_vec());
        Ok(())
    }

    fn next_batch(&mut self) -> miso_records::Result<Option<&[Piece]>> {
        let total = self.columns[0].len();
        if self.next >= total {
            return Ok(None);
        }
        let size = self.sizes[self.batch % self.sizes.len()].min(total - self.next);
        self.batch += 1;
        let per = size.div_ceil(self.pieces).max(1);
        self.out.clear();
        let mut start = self.next;
        while start < self.next + size {
            let end = (start + per).min(self.next + size);
            let mut piece = Piece::default();
            piece.clear(self.columns.len());
            for (c, column) in self.columns.iter().enumerate() {
                if self.selected.as_ref().is_none_or(|s| s.contains(&c)) {
                    piece.columns[c].extend_from_slice(&column[start..end]);
                }
            }
            piece.lines.extend((start..end).map(|l| l as u64));
            self.out.push(piece);
            start = end;
        }
        self.next += size;
        Ok(Some(&self.out))
    }

    fn missing_rate(&self) -> ReadError {
        ReadError::file(Path::new("fake"), ErrorKind::NoRate("no rate".into()))
    }
}

fn input_columns() -> (Vec<String>, Vec<Vec<f64>>) {
    read_table("input.csv")
}

#[test]
fn batch_boundaries_change_nothing() {
    let (names, columns) = input_columns();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let definitions = all_definitions();
    let run = |sizes: &[usize], pieces: usize| {
        let fake = Fake::new(&names, columns.clone(), sizes, pieces);
        let mut derived = Derived::new(Box::new(fake), &definitions, Some(500.0)).unwrap();
        read_all(&mut derived).unwrap()
    };
    let (whole, lines) = run(&[1_000_000], 1);
    assert_eq!(lines, (0..1000).collect::<Vec<u64>>());
    let cuts: [(&[usize], usize); 8] = [
        (&[1], 1),
        (&[2], 1),
        (&[3], 1),
        (&[7], 1),
        (&[1000], 1),
        (&[1, 2, 3, 7, 1000], 1),
        (&[7, 1, 1, 2, 3], 3),
        (&[100], 7),
    ];
    for (sizes, pieces) in cuts {
        let (columns, got_lines) = run(sizes, pieces);
        assert_eq!(got_lines, lines, "{sizes:?} in {pieces}");
        for (c, (a, b)) in columns.iter().zip(&whole).enumerate() {
            let a: Vec<u64> = a.iter().map(|v| v.to_bits()).collect();
            let b: Vec<u64> = b.iter().map(|v| v.to_bits()).collect();
            assert_eq!(a, b, "column {c}, batches {sizes:?} in {pieces} pieces");
        }
    }
}

fn fake(columns: Vec<Vec<f64>>, sizes: &[usize]) -> Fake {
    let names = ["a", "b", "c"];
    Fake::new(&names[..columns.len()], columns, sizes, 1)
}

fn derive_values(
    columns: Vec<Vec<f64>>,
    definitions: &[&str],
    fs: f64,
    sizes: &[usize],
) -> Vec<Vec<f64>> {
    let sources = columns.len();
    let mut derived = Derived::new(Box::new(fake(columns, sizes)), definitions, Some(fs)).unwrap();
    let (mut out, _) = read_all(&mut derived).unwrap();
    out.split_off(sources)
}

#[test]
fn end_and_start_rules() {
    let x = vec![1.0, 4.0, 9.0, 16.0, 25.0];
    for sizes in [&[1][..], &[2], &[5]] {
        let got = derive_values(
            vec![x.clone()],
            &[
                "d=diff(a)",
                "g=gradient(a)",
                "i=integral(a)",
                "l=lag(a, 2)",
                "l9=lag(a, 9)",
                "s=sign(a - 9)",
                // Far longer than the record: nothing is reserved for it.
                "lhuge=lag(a, 800000000003)",
            ],
            2.0,
            sizes,
        );
        assert_eq!(got[0], [6.0, 10.0, 14.0, 18.0, 18.0]);
        assert_eq!(got[1], [6.0, 8.0, 12.0, 16.0, 18.0]);
        assert_eq!(got[2], [0.0, 1.25, 4.5, 10.75, 21.0]);
        assert_eq!(got[3], [1.0, 1.0, 1.0, 4.0, 9.0]);
        assert_eq!(got[4], [1.0; 5]);
        assert_eq!(got[5], [-1.0, -1.0, 0.0, 1.0, 1.0]);
        assert_eq!(got[6], [1.0; 5]);
    }
    // One sample: no difference exists, so diff and gradient give 0.
    let got = derive_values(
        vec![vec![3.0]],
        &[
            "d=diff(a)",
            "g=gradient(a)",
            "i=integral(a)",
            "dd=diff(diff(a))",
        ],
        10.0,
        &[1],
    );
    assert_eq!(got, [[0.0], [0.0], [0.0], [0.0]]);
    // Two samples: both ends are the one difference.
    let got = derive_values(
        vec![vec![1.0, 2.0]],
        &["d=diff(a)", "g=gradient(a)"],
        10.0,
        &[1],
    );
    assert_eq!(got, [[10.0, 10.0], [10.0, 10.0]]);
}

#[test]
fn operators_and_precedence() {
    let a = vec![2.0, -3.0, 0.5];
    let b = vec![4.0, 2.0, -1.0];
    let got = derive_values(
        vec![a, b],
        &[
            "p=-a^2",
            "q=a^2^3",
            "r=(a - b) / 2 * b",
            "s=a - b - 1",
            "t=2*-a",
            "u=a^0 + b^-1",
            "v=1e-3 * a + .5",
            "w=p + q",
        ],
        1.0,
        &[2],
    );
    assert_eq!(got[0], [-4.0, -9.0, -0.25]);
    assert_eq!(got[1], [256.0, 6561.0, 0.5f64.powi(8)]);
    assert_eq!(got[2], [-4.0, -5.0, -0.75]);
    assert_eq!(got[3], [-3.0, -6.0, 0.5]);
    assert_eq!(got[4], [-4.0, 6.0, -1.0]);
    assert_eq!(got[5], [1.25, 1.5, 0.0]);
    assert_eq!(
        got[6],
        [1e-3 * 2.0 + 0.5, 1e-3 * -3.0 + 0.5, 1e-3 * 0.5 + 0.5]
    );
    assert_eq!(got[7], [252.0, 6552.0, -0.25 + 0.5f64.powi(8)]);
}

#[test]
fn selecting_a_derived_channel_selects_what_it_reads() {
    let columns = vec![vec![1.0, 2.0, 4.0], vec![5.0, 6.0, 7.0], vec![0.0; 3]];
    let source = fake(columns, &[1]);
    let seen = source.seen.clone();
    let mut derived = Derived::new(
        Box::new(source),
        &["d=diff(b)", "e=d * a", "f=c + 1"],
        Some(1.0),
    )
    .unwrap();
    assert_eq!(derived.column("e").unwrap(), 4);
    // e reads b (through d) and a; c is selected on its own; f is not computed.
    derived.select(&[4, 2]).unwrap();
    assert_eq!(seen.lock().unwrap().clone().unwrap(), [0, 1, 2]);
    assert_eq!(derived.delay(), 1);
    let (out, lines) = read_all(&mut derived).unwrap();
    assert_eq!(lines, [0, 1, 2]);
    assert_eq!(out[0], [1.0, 2.0, 4.0]);
    assert!(out[3].is_empty() && out[5].is_empty());
    assert_eq!(out[4], [1.0, 2.0, 4.0]);

    // Selecting source channels only: nothing derived, nothing held back.
    let source = fake(vec![vec![1.0, 2.0], vec![3.0, 4.0]], &[1]);
    let seen = source.seen.clone();
    let mut derived = Derived::new(Box::new(source), &["d=diff(b)"], Some(1.0)).unwrap();
    derived.select(&[1]).unwrap();
    assert_eq!(seen.lock().unwrap().clone().unwrap(), [1]);
    assert_eq!(derived.delay(), 0);
    let pieces = derived.next_batch().unwrap().unwrap();
    assert_eq!(pieces[0].rows(), 1);
    assert!(pieces[0].columns[0].is_empty() && pieces[0].columns[2].is_empty());

    let mut derived = Derived::new(Box::new(fake(vec![vec![1.0]], &[1])), &["d=a"], None).unwrap();
    let message = derived.select(&[5]).unwrap_err().to_string();
    assert!(message.contains("column 6 does not exist"), "{message}");
}

#[test]
fn a_value_that_is_not_finite_stops_the_read() {
    let source = fake(vec![vec![4.0, 1.0, -1.0, 9.0]], &[1]);
    let mut derived = Derived::new(Box::new(source), &["r=sqrt(a)"], None).unwrap();
    let error = read_all(&mut derived).unwrap_err();
    let message = error.to_string();
    assert!(
        message.contains("derived channel 'r' (r=sqrt(a)) is NaN at data row 3, numbered 2"),
        "{message}"
    );
}

#[test]
fn info_and_passthrough() {
    let source = fake(vec![vec![1.0, 2.0, 3.0]], &[2]);
    let mut derived = Derived::new(Box::new(source), &[] as &[&str], None).unwrap();
    assert_eq!(derived.info().names, ["a"]);
    assert!(derived.derived_names().is_empty());
    let (out, _) = read_all(&mut derived).unwrap();
    assert_eq!(out, [[1.0, 2.0, 3.0]]);
    assert_eq!(derived.info().rows, 3);
}

fn parse_error(definitions: &[&str], fs: Option<f64>) -> DeriveError {
    let source = fake(vec![vec![1.0], vec![2.0]], &[1]);
    match Derived::new(Box::new(source), definitions, fs) {
        Ok(_) => panic!("{definitions:?} was accepted"),
        Err(error) => error,
    }
}

/// The error's position, and its message, which must hold `needle`.
fn position_of(definition: &str, needle: &str) -> usize {
    let error = parse_error(&[definition], Some(100.0));
    assert_eq!(error.expression, definition);
    assert!(error.message.contains(needle), "{error}");
    assert_eq!(
        error.to_string(),
        format!(
            "{definition}: position {}: {}",
            error.position, error.message
        )
    );
    error.position
}

#[test]
fn parse_errors_name_the_position() {
    let expected = "expected a number, a channel or '('";
    assert_eq!(position_of("v2=(a*", expected), 7);
    assert_eq!(position_of("v=a + * b", expected), 7);
    assert_eq!(position_of("v=", expected), 3);
    assert_eq!(
        position_of("v=(a + b", "expected ')' to close the '(' at position 3"),
        9
    );
    assert_eq!(position_of("v=a b", "expected an operator"), 5);
    assert_eq!(position_of("v=2a", "expected an operator"), 4);
    assert_eq!(position_of("v=a $ b", "unexpected character '$'"), 5);
    assert_eq!(position_of("v=`a b", "not closed"), 3);
    assert_eq!(
        position_of("=a", "the name of the derived channel first"),
        1
    );
    assert_eq!(position_of("v a", "expected '=' after the name"), 3);
    // Unknown channels list those available (earlier derived ones included).
    let error = parse_error(&["w=a", "v=a + zz"], None);
    assert_eq!((error.expression.as_str(), error.position), ("v=a + zz", 7));
    assert_eq!(error.message, "unknown channel 'zz' (channels: a, b, w)");
    assert_eq!(position_of("v=a/b", "divide with spaces"), 3);
    // Exponents: whole numbers only.
    assert_eq!(position_of("v=a^0.5", "whole number"), 5);
    assert!(parse_error(&["v=a^0.5"], None).message.contains("use sqrt"));
    assert_eq!(position_of("v=a^b", "whole number"), 5);
    assert_eq!(position_of("v=a^1e2", "whole number"), 5);
    assert_eq!(position_of("v=a^(-2", "expected ')'"), 8);
    assert_eq!(position_of("v=a^2^-1", "is not a whole number"), 6);
    assert_eq!(position_of("v=a^99999999999", "too large"), 5);
    // Functions.
    assert_eq!(position_of("v=1 + cos(a)", "unknown function 'cos'"), 7);
    assert_eq!(
        position_of("v=abs(a, b)", "abs takes 1 argument (abs(x)), got 2"),
        3
    );
    assert_eq!(position_of("v=diff()", "got 0"), 3);
    assert_eq!(
        position_of("v=lag(a)", "lag takes 2 arguments (lag(x, k)), got 1"),
        3
    );
    assert_eq!(position_of("v=lag(a, 1, 2)", "got 3"), 3);
    assert_eq!(position_of("v=lag(a, -1)", "non-negative whole number"), 10);
    assert_eq!(
        position_of("v=lag(a, 1.5)", "non-negative whole number"),
        10
    );
    assert_eq!(position_of("v=lag(a, b)", "non-negative whole number"), 10);
    assert_eq!(position_of("v=abs(a", "expected ',' or ')'"), 8);
    // Names already taken.
    assert_eq!(
        position_of("a=b * 2", "'a' is already a channel of the record"),
        1
    );
    let error = parse_error(&["w=a", " w=b"], None);
    assert_eq!(error.position, 2);
    assert!(
        error.message.contains("an earlier derived channel"),
        "{error}"
    );
    // The rate.
    let error = parse_error(&["v=a + integral(b)"], None);
    assert_eq!(error.position, 7);
    assert!(error.message.contains("needs the sampling rate"), "{error}");
    let error = parse_error(&["v=gradient(b)"], Some(0.0));
    assert_eq!(error.position, 3);
    assert!(error.message.contains("positive number of Hz"), "{error}");
    // Positions count characters, not bytes.
    assert_eq!(position_of("`ä`=a +", expected), 8);
}

#[test]
fn quoted_names_and_names_with_dots_and_slashes() {
    let source = Fake::new(
        &["accel x", "grp/ch.1", "abs"],
        vec![vec![1.0, -2.0], vec![3.0, 4.0], vec![5.0, 6.0]],
        &[1],
        1,
    );
    let mut derived = Derived::new(
        Box::new(source),
        &[
            "`s um`=`accel x` + grp/ch.1 / 2",
            "\"t`q\"=`s um` * abs(abs)",
            "u=abs",
        ],
        None,
    )
    .unwrap();
    assert_eq!(derived.derived_names(), ["s um", "t`q", "u"]);
    let (out, _) = read_all(&mut derived).unwrap();
    assert_eq!(out[3], [2.5, 0.0]);
    assert_eq!(out[4], [12.5, 0.0]);
    assert_eq!(out[5], [5.0, 6.0]);
}

#[test]
fn nonlinear_shorthand() {
    let terms = nonlinear_terms("x:square, x:cube,accel x:abs-square").unwrap();
    assert_eq!(
        terms,
        [
            ("x_square".to_string(), "x^2".to_string()),
            ("x_cube".to_string(), "x^3".to_string()),
            (
                "accel x_abs_square".to_string(),
                "`accel x`*abs(`accel x`)".to_string()
            ),
        ]
    );
    assert_eq!(
        definition("accel x_abs_square", &terms[2].1),
        "`accel x_abs_square`=`accel x`*abs(`accel x`)"
    );
    let source = fake(vec![vec![-2.0, 3.0]], &[1]);
    let definitions: Vec<String> = nonlinear_terms("a:square,a:cube,a:abs-square")
        .unwrap()
        .iter()
        .map(|(n, e)| definition(n, e))
        .collect();
    let mut derived = Derived::new(Box::new(source), &definitions, None).unwrap();
    let (out, _) = read_all(&mut derived).unwrap();
    assert_eq!(out[1..], [[4.0, 9.0], [-8.0, 27.0], [-4.0, 9.0]]);

    let error = nonlinear_terms("x:square,x:qube").unwrap_err();
    assert_eq!(error.position, 12);
    assert!(
        error.message.contains("unknown nonlinear term 'qube'"),
        "{error}"
    );
    let error = nonlinear_terms("x:square, y").unwrap_err();
    assert_eq!(error.position, 11);
    assert!(error.message.contains("expected CHANNEL:TERM"), "{error}");
    let error = nonlinear_terms(":cube").unwrap_err();
    assert_eq!(error.position, 1);
}
