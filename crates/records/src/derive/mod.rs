//! Derived channels: new columns computed from a record's channels while it streams, in
//! constant memory (`v=diff(x)`, `p=force*v`, `x_cube=x^3`).
//!
//! [`Derived`] wraps any [`RecordSource`] and is one itself: its names are the source's
//! names followed by the derived names, and every batch it hands out holds the derived
//! columns next to the source's, row for row.
//!
//! # Definitions
//!
//! A definition is `NAME=EXPR`. Later definitions may use the names of earlier ones.
//!
//! ```text
//! definition := name '=' expr
//! expr       := term (('+' | '-') term)*
//! term       := unary (('*' | '/') unary)*
//! unary      := '-' unary | power
//! power      := primary ('^' exponent)?
//! exponent   := integer ('^' exponent)?            (right-associative: x^2^3 = x^(2^3))
//! integer    := '-'? digits | '(' '-'? digits ')'
//! primary    := number | name | function '(' expr ')' | 'lag' '(' expr ',' digits ')'
//!             | '(' expr ')'
//! function   := 'abs' | 'sign' | 'sqrt' | 'diff' | 'gradient' | 'integral'
//! name       := [A-Za-z_][A-Za-z0-9_./]*  |  '`' any text without '`' '`'
//!             |  '"' any text without '"' '"'
//! number     := digits ('.' digits?)? exponent-part? | '.' digits exponent-part?
//! ```
//!
//! White space between tokens is ignored. A bare name takes in `.` and `/` (rig channels are
//! named `group/channel`), so a division right after a name needs a space: `x / 2`, not
//! `x/2` (which names a channel `x/2`). A name with other characters (spaces, `-`, `:`) is
//! written in backticks or double quotes: `` `accel x` `` or `"accel x"` (there is no
//! escape: a name holding both quote characters cannot be written). An identifier
//! directly followed by `(` is a function; otherwise it names a channel (so a channel may be
//! called `abs`).
//!
//! `^` takes a whole-number exponent only (`x^0.5` is refused: write `sqrt(x)`), binds
//! tighter than unary minus (`-x^2` is `-(x^2)`) and is computed by repeated squaring and
//! multiplication from the lowest bit of the exponent, so `x^2` is `x*x` and `x^3` is
//! `(x*x)*x`, exactly; `x^0` is 1 and `x^-n` is `1/x^n`. numpy's `x**2` is `x*x` and its
//! `x**-1` is `1/x`, the same values; its other powers (`x**3`, `x**-2`) call the C
//! library's `pow`, which rounds once, so they may differ from `x^3` here in the last bit
//! or two.
//!
//! # Functions
//!
//! With `n` samples `x[0..n]` and the sampling rate `fs` (`h = 1/fs`):
//!
//! * `abs(x)`, `sqrt(x)`; `sign(x)` as numpy: −1, 0 or 1 (`sign(-0) = 0`).
//! * `diff(x)`: the forward difference `(x[k+1] − x[k])·fs`; the last sample repeats the
//!   last difference (a record of one sample gives 0).
//! * `gradient(x)`: as `numpy.gradient(x, 1/fs)`: `(x[k+1] − x[k−1])/(2h)` inside,
//!   `(x[1] − x[0])/h` first and `(x[n−1] − x[n−2])/h` last (one sample gives 0).
//! * `integral(x)`: the cumulative trapezoid from 0, as
//!   `scipy.integrate.cumulative_trapezoid(x, dx=1/fs, initial=0)`: `y[0] = 0`,
//!   `y[k] = y[k−1] + h·(x[k] + x[k−1])/2`.
//! * `lag(x, k)`: `y[n] = x[n−k]` for `n ≥ k`, and `x[0]` before (the first sample is held,
//!   so a lagged channel starts at its own first value rather than jumping from 0); `k` is
//!   a whole number of samples written as a literal.
//!
//! The arithmetic is done in exactly the order written above (`diff` multiplies by `fs`,
//! `gradient` and `integral` use `h = 1/fs` as numpy and scipy do), so the values equal
//! numpy's and scipy's bit for bit (but for the powers said above).
//!
//! # Streaming
//!
//! `diff` and `gradient` need the next sample, so the derived columns lag one sample behind
//! the source per nested `diff` or `gradient`; the wrapper holds back that many rows of
//! every column (with their lines) and hands them out once the values are known, the last
//! ones at the end of the record with the end rules above. `lag(x, k)` keeps `k` samples of
//! history and `integral` a running sum. A name of an earlier derived channel stands for
//! its expression, which is evaluated again (with the same values). The values do not depend on how the source cuts
//! the record into batches: every value is computed from the same operands in the same
//! order whatever the cuts.
//!
//! The rate `fs` is a constructor argument: the caller must know it before the first row
//! (`--fs`, or the rate the file states), because a CSV time column tells its rate only
//! once it has been read to the end. It is needed only by `diff`, `gradient` and
//! `integral`.
//!
//! A derived value that is not finite (`sqrt` of a negative number, a division by 0) stops
//! the read with an error naming the channel and the row, as a reader does for a NaN.
//!
//! # Nonlinear inputs
//!
//! [`nonlinear_terms`] turns the shorthand `X:square,X:cube,X:abs-square` into the
//! definitions `X_square=X^2`, `X_cube=X^3` and `X_abs_square=X*abs(X)` (x·|x|).

mod eval;
mod parse;

use crate::batch::{Piece, RecordInfo};
use crate::error::{ErrorKind, Neutral, OptionWords, ReadError, ReadOption, Result};
use crate::source::RecordSource;
use eval::Node;
use parse::{parse_definition, Definition, Expr, Scope};
use std::fmt;

/// A definition (or a nonlinear-term shorthand) that cannot be used: the text, the 1-based
/// character position of the problem in it, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeriveError {
    /// The definition as given (`v=diff(x)`), or the whole shorthand list.
    pub expression: String,
    /// 1-based character position in [`expression`](Self::expression) (one past the last
    /// character when the text ends too early).
    pub position: usize,
    /// What is wrong there.
    pub message: String,
    /// The reading option that would resolve it, if one does (the rate, for a function that
    /// needs it before the record is read); the front end words the remedy.
    pub option: Option<ReadOption>,
}

impl DeriveError {
    fn new(expression: &str, position: usize, message: impl Into<String>) -> Self {
        DeriveError {
            expression: expression.to_string(),
            position,
            message: message.into(),
            option: None,
        }
    }

    /// `expression: position N: what`, with the remedy's option named by `words`.
    pub fn message(&self, words: &dyn OptionWords) -> String {
        let mut message = format!(
            "{}: position {}: {}",
            self.expression, self.position, self.message
        );
        if let Some(option) = self.option {
            message.push_str(": ");
            message.push_str(&words.give(option));
        }
        message
    }

    /// This error as a [`ReadError`] of kind [`ErrorKind::Option`] about `source`'s file,
    /// for callers that report every failure as a read error.
    pub fn into_read_error(self, source: &crate::batch::Source) -> ReadError {
        source.error(ErrorKind::Option(self.to_string()))
    }
}

impl fmt::Display for DeriveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message(&Neutral))
    }
}

impl std::error::Error for DeriveError {}

/// Whether `name` can be written bare in an expression (`[A-Za-z_][A-Za-z0-9_./]*`).
fn is_bare_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(is_name_char)
}

fn is_name_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '/')
}

/// `name` as an expression writes it: bare if it can be, else in backticks (or in double
/// quotes if it holds a backtick).
fn quoted(name: &str) -> String {
    if is_bare_name(name) {
        name.to_string()
    } else if name.contains('`') {
        format!("\"{name}\"")
    } else {
        format!("`{name}`")
    }
}

/// The nonlinear-input shorthand: `X:square,X:cube,X:abs-square` (any channels, any order)
/// as `(name, expression)` pairs: `X_square` = `X^2`, `X_cube` = `X^3` and
/// `X_abs_square` = `X*abs(X)` (x·|x|). A channel that cannot be written bare is quoted in
/// the expression (`` `accel x`^2 ``); [`definition`] makes the text for [`Derived::new`],
/// quoting the new name where it needs it.
///
/// An item without `:`, with an empty channel or an unknown term is refused, with its
/// position in `spec`.
pub fn nonlinear_terms(spec: &str) -> std::result::Result<Vec<(String, String)>, DeriveError> {
    let mut terms = Vec::new();
    let mut start = 1; // 1-based character position of the item
    for item in spec.split(',') {
        let length = item.chars().count();
        let lead = item.chars().take_while(|c| c.is_whitespace()).count();
        let trimmed = item.trim();
        let Some((channel, kind)) = trimmed.rsplit_once(':') else {
            return Err(DeriveError::new(
                spec,
                start + lead,
                format!("expected CHANNEL:TERM (square, cube or abs-square), got '{trimmed}'"),
            ));
        };
        let channel = channel.trim();
        let kind_position = start + lead + trimmed.chars().count() - kind.chars().count()
            + kind.chars().take_while(|c| c.is_whitespace()).count();
        if channel.is_empty() {
            return Err(DeriveError::new(
                spec,
                start + lead,
                "the channel before ':' is empty",
            ));
        }
        let q = quoted(channel);
        let (suffix, expression) = match kind.trim() {
            "square" => ("square", format!("{q}^2")),
            "cube" => ("cube", format!("{q}^3")),
            "abs-square" => ("abs_square", format!("{q}*abs({q})")),
            other => {
                return Err(DeriveError::new(
                    spec,
                    kind_position,
                    format!("unknown nonlinear term '{other}' (square, cube or abs-square)"),
                ))
            }
        };
        terms.push((format!("{channel}_{suffix}"), expression));
        start += length + 1;
    }
    Ok(terms)
}

/// The definition `name=expression`, with the name quoted if it cannot be written bare.
pub fn definition(name: &str, expression: &str) -> String {
    format!("{}={expression}", quoted(name))
}

// ---------------------------------------------------------------------------------------
// The wrapper

/// A record with derived channels: the source's columns followed by one column per
/// definition, computed while the record streams (see the [module](self) documentation).
///
/// Rows come out in the source's order with the source's `lines`, all columns aligned; the
/// last rows of a record whose definitions look ahead (`diff`, `gradient`) come out only
/// once the source has ended.
pub struct Derived {
    source: Box<dyn RecordSource>,
    /// The source's column count.
    source_columns: usize,
    definitions: Vec<Definition>,
    /// The rate handed to `diff`, `gradient` and `integral` (1 when none uses it).
    fs: f64,
    /// The evaluator of each definition; `None` for one not [selected](RecordSource::select).
    nodes: Vec<Option<Node>>,
    /// The source's columns used by the active definitions (to check that they are read).
    needed: Vec<usize>,
    /// Source rows read but not yet handed out, column by column, and their lines.
    pending: Vec<Vec<f64>>,
    pending_lines: Vec<u64>,
    /// Derived values computed but not yet handed out, per definition.
    queues: Vec<Vec<f64>>,
    output: Vec<Piece>,
    /// Rows handed out.
    rows: usize,
    started: bool,
    ended: bool,
}

impl Derived {
    /// Wrap `source` with `definitions` (`NAME=EXPR` each, see the [module](self)
    /// documentation), in order: each may use the source's channels and the definitions
    /// before it.
    ///
    /// `fs` is the sampling rate in Hz, needed only by `diff`, `gradient` and `integral`
    /// (refused without it): the caller must know it before the first row, from `--fs` or
    /// the rate the file states ([`RecordSource::stated_rate`]), or from a time column read
    /// through first.
    ///
    /// Every definition is checked here: syntax, channel names (an unknown one is named
    /// with the list of those available), functions and their arguments, exponents, and
    /// that the new name is not taken. The error gives the definition and the position.
    pub fn new(
        source: Box<dyn RecordSource>,
        definitions: &[impl AsRef<str>],
        fs: Option<f64>,
    ) -> std::result::Result<Self, DeriveError> {
        let source_names = source.info().names;
        let mut parsed: Vec<Definition> = Vec::with_capacity(definitions.len());
        let mut scope_derived: Vec<(String, Expr)> = Vec::new();
        let mut rate = 1.0;
        for text in definitions {
            let text = text.as_ref();
            let (definition, needs_rate) = parse_definition(
                text,
                Scope {
                    source: &source_names,
                    derived: &scope_derived,
                },
            )?;
            if let Some((position, func)) = needs_rate {
                let name = func.name();
                match fs {
                    None => {
                        return Err(DeriveError {
                            option: Some(ReadOption::Fs),
                            ..DeriveError::new(
                                text,
                                position,
                                format!(
                                    "{name}() needs the sampling rate, which is not known before the record is read"
                                ),
                            )
                        })
                    }
                    Some(fs) if !(fs.is_finite() && fs > 0.0) => {
                        return Err(DeriveError::new(
                            text,
                            position,
                            format!(
                                "{name}() needs a sampling rate of a positive number of Hz, got {fs}"
                            ),
                        ))
                    }
                    Some(fs) => rate = fs,
                }
            }
            scope_derived.push((definition.name.clone(), definition.expr.clone()));
            parsed.push(definition);
        }
        let source_columns = source_names.len();
        let count = parsed.len();
        let mut derived = Derived {
            source,
            source_columns,
            definitions: parsed,
            fs: rate,
            nodes: Vec::new(),
            needed: Vec::new(),
            pending: vec![Vec::new(); source_columns],
            pending_lines: Vec::new(),
            queues: vec![Vec::new(); count],
            output: vec![Piece::default()],
            rows: 0,
            started: false,
            ended: false,
        };
        derived.activate(&vec![true; count]);
        Ok(derived)
    }

    /// The derived channels' names, in order (they follow the source's in
    /// [`info`](RecordSource::info)).
    pub fn derived_names(&self) -> Vec<&str> {
        self.definitions.iter().map(|d| d.name.as_str()).collect()
    }

    /// The definitions as given, in order.
    pub fn definitions(&self) -> Vec<&str> {
        self.definitions.iter().map(|d| d.text.as_str()).collect()
    }

    /// The most rows held back behind the source: the deepest nesting of `diff` and
    /// `gradient` among the channels computed.
    pub fn delay(&self) -> usize {
        self.definitions
            .iter()
            .zip(&self.nodes)
            .filter(|(_, node)| node.is_some())
            .map(|(d, _)| d.expr.delay())
            .max()
            .unwrap_or(0)
    }

    /// Build the evaluators of the definitions marked in `active`.
    fn activate(&mut self, active: &[bool]) {
        self.nodes = self
            .definitions
            .iter()
            .zip(active)
            .map(|(d, &on)| on.then(|| Node::build(&d.expr, self.fs)))
            .collect();
        let mut needed = Vec::new();
        for (d, &on) in self.definitions.iter().zip(active) {
            if on {
                d.expr.columns(&mut needed);
            }
        }
        needed.sort_unstable();
        needed.dedup();
        self.needed = needed;
    }

    /// Take in a batch of the source: keep its rows and feed them to the evaluators.
    fn take_in(&mut self) -> Result<bool> {
        let Some(pieces) = self.source.next_batch()? else {
            return Ok(false);
        };
        for piece in pieces {
            let rows = piece.rows();
            let mut views: Vec<&[f64]> = Vec::with_capacity(self.source_columns);
            for c in 0..self.source_columns {
                views.push(piece.columns.get(c).map_or(&[][..], Vec::as_slice));
            }
            if let Some(&c) = self.needed.iter().find(|&&c| views[c].len() != rows) {
                let info = self.source.info();
                return Err(info.source.error(ErrorKind::Invalid(format!(
                    "the derived channels need column '{}', which the source did not read",
                    info.names[c]
                ))));
            }
            for (pending, view) in self.pending.iter_mut().zip(&views) {
                if view.len() == rows {
                    pending.extend_from_slice(view);
                }
            }
            self.pending_lines.extend_from_slice(&piece.lines);
            for (node, queue) in self.nodes.iter_mut().zip(&mut self.queues) {
                if let Some(node) = node {
                    node.feed(&views, rows, queue);
                }
            }
        }
        Ok(true)
    }

    /// Rows whose every column is known.
    fn ready(&self) -> usize {
        self.nodes
            .iter()
            .zip(&self.queues)
            .filter(|(node, _)| node.is_some())
            .map(|(_, queue)| queue.len())
            .fold(self.pending_lines.len(), usize::min)
    }

    /// Move the first `ready` rows into the output piece.
    fn hand_out(&mut self, ready: usize) -> Result<()> {
        for (j, queue) in self.queues.iter().enumerate() {
            if self.nodes[j].is_none() {
                continue;
            }
            if let Some(i) = queue[..ready].iter().position(|v| !v.is_finite()) {
                let definition = &self.definitions[j];
                return Err(self.source.info().source.error(ErrorKind::Invalid(format!(
                    "derived channel '{}' ({}) is {} at data row {}, numbered {} in the source (its file line, or its 0-based sample for binary formats): derived values must be finite",
                    definition.name,
                    definition.text,
                    queue[i],
                    self.rows + i + 1,
                    self.pending_lines[i]
                ))));
            }
        }
        let piece = &mut self.output[0];
        piece.clear(self.source_columns + self.definitions.len());
        for (column, pending) in piece.columns.iter_mut().zip(&mut self.pending) {
            if pending.len() >= ready {
                column.extend(pending.drain(..ready));
            } else {
                pending.clear();
            }
        }
        piece.lines.extend(self.pending_lines.drain(..ready));
        for ((column, queue), node) in piece.columns[self.source_columns..]
            .iter_mut()
            .zip(&mut self.queues)
            .zip(&self.nodes)
        {
            if node.is_some() {
                column.extend(queue.drain(..ready));
            }
        }
        self.rows += ready;
        Ok(())
    }
}

impl RecordSource for Derived {
    fn info(&self) -> RecordInfo {
        let mut info = self.source.info();
        info.names
            .extend(self.definitions.iter().map(|d| d.name.clone()));
        info.rows = self.rows;
        info
    }

    /// Selecting a derived channel selects the source channels it is computed from; only
    /// the derived channels selected are computed (the others are left empty).
    fn select(&mut self, columns: &[usize]) -> Result<()> {
        let info = self.info();
        if self.started {
            return Err(info.source.error(ErrorKind::Option(
                "channels must be selected before the first batch is read".to_string(),
            )));
        }
        let mut active = vec![false; self.definitions.len()];
        let mut wanted = Vec::new();
        for &c in columns {
            if c < self.source_columns {
                wanted.push(c);
            } else if let Some(on) = active.get_mut(c - self.source_columns) {
                *on = true;
            } else {
                return Err(info.source.error(ErrorKind::Channel(format!(
                    "column {} does not exist: there are {} columns ({})",
                    c + 1,
                    info.names.len(),
                    info.names.join(", ")
                ))));
            }
        }
        self.activate(&active);
        wanted.extend_from_slice(&self.needed);
        wanted.sort_unstable();
        wanted.dedup();
        self.source.select(&wanted)
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        self.started = true;
        loop {
            if !self.ended && !self.take_in()? {
                self.ended = true;
                for (node, queue) in self.nodes.iter_mut().zip(&mut self.queues) {
                    if let Some(node) = node {
                        node.finish(queue);
                    }
                }
            }
            let ready = self.ready();
            if ready > 0 {
                self.hand_out(ready)?;
                return Ok(Some(&self.output[..]));
            }
            if self.ended {
                return Ok(None);
            }
        }
    }

    fn time_column(&self) -> Option<usize> {
        self.source.time_column()
    }

    fn stated_rate(&self) -> Option<(f64, String)> {
        self.source.stated_rate()
    }

    fn missing_rate(&self) -> ReadError {
        self.source.missing_rate()
    }

    fn warnings(&self) -> Vec<String> {
        self.source.warnings()
    }

    /// The source's shapes, then each derived channel's: the shortest length of the
    /// channels it is computed from, at their rate where they share one (unknown for a
    /// definition of no channel).
    fn shapes(&self) -> Vec<crate::ChannelShape> {
        let mut shapes = self.source.shapes();
        if shapes.is_empty() {
            return shapes;
        }
        for definition in &self.definitions {
            let mut columns = Vec::new();
            definition.expr.columns(&mut columns);
            let used: Vec<crate::ChannelShape> = columns.iter().map(|&c| shapes[c]).collect();
            let samples = used.iter().filter_map(|s| s.samples).min();
            let rate = used.first().and_then(|s| s.rate_hz);
            let shared = used.iter().all(|s| {
                crate::ChannelShape {
                    samples: None,
                    rate_hz: rate,
                }
                .agrees(&crate::ChannelShape {
                    samples: None,
                    rate_hz: s.rate_hz,
                })
            });
            shapes.push(crate::ChannelShape {
                samples,
                rate_hz: rate.filter(|_| shared),
            });
        }
        shapes
    }

    /// The recording's units, then none for the derived channels (an expression's unit is
    /// not worked out).
    fn units(&self) -> Vec<String> {
        let mut units = self.source.units();
        if !units.is_empty() {
            units.extend(self.definitions.iter().map(|_| String::new()));
        }
        units
    }
}
