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

use crate::batch::{Piece, RecordInfo};
use crate::error::{ErrorKind, Neutral, OptionWords, ReadError, ReadOption, Result};
use crate::source::RecordSource;
use std::collections::VecDeque;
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
// Parsing

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Name(String),
    Number { value: f64, whole: Option<i64> },
    Symbol(char),
    End,
}

/// A token and its 1-based character position.
type Located = (Token, usize);

fn lex(text: &str) -> std::result::Result<Vec<Located>, DeriveError> {
    let chars: Vec<char> = text.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let position = i + 1;
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && is_name_char(chars[i]) {
                i += 1;
            }
            let name: String = chars[start..i].iter().collect();
            tokens.push((Token::Name(name), position));
        } else if c == '`' || c == '"' {
            let Some(length) = chars[i + 1..].iter().position(|&d| d == c) else {
                return Err(DeriveError::new(
                    text,
                    position,
                    format!("the name opened with {c} here is not closed"),
                ));
            };
            let name: String = chars[i + 1..i + 1 + length].iter().collect();
            if name.trim().is_empty() {
                return Err(DeriveError::new(text, position, "empty channel name"));
            }
            tokens.push((Token::Name(name), position));
            i += length + 2;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            let start = i;
            let digits = |i: &mut usize| {
                while *i < chars.len() && chars[*i].is_ascii_digit() {
                    *i += 1;
                }
            };
            digits(&mut i);
            let mut whole = true;
            if i < chars.len() && chars[i] == '.' {
                whole = false;
                i += 1;
                digits(&mut i);
            }
            if i < chars.len() && matches!(chars[i], 'e' | 'E') {
                let sign = usize::from(matches!(chars.get(i + 1), Some('+' | '-')));
                if chars.get(i + 1 + sign).is_some_and(|d| d.is_ascii_digit()) {
                    whole = false;
                    i += 1 + sign;
                    digits(&mut i);
                }
            }
            let literal: String = chars[start..i].iter().collect();
            let value: f64 = literal.parse().map_err(|_| {
                DeriveError::new(text, position, format!("'{literal}' is not a number"))
            })?;
            let whole = if whole { literal.parse().ok() } else { None };
            tokens.push((Token::Number { value, whole }, position));
        } else if "+-*/^(),=".contains(c) {
            tokens.push((Token::Symbol(c), position));
            i += 1;
        } else {
            return Err(DeriveError::new(
                text,
                position,
                format!("unexpected character '{c}'"),
            ));
        }
    }
    tokens.push((Token::End, chars.len() + 1));
    Ok(tokens)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Func {
    Abs,
    Sign,
    Sqrt,
    Diff,
    Gradient,
    Integral,
}

impl Func {
    fn name(self) -> &'static str {
        match self {
            Func::Abs => "abs",
            Func::Sign => "sign",
            Func::Sqrt => "sqrt",
            Func::Diff => "diff",
            Func::Gradient => "gradient",
            Func::Integral => "integral",
        }
    }
}

const FUNCTIONS: &str = "abs, sign, sqrt, diff, gradient, integral, lag";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Add,
    Sub,
    Mul,
    Div,
}

/// A parsed expression; channels are source columns (earlier derived channels are
/// substituted by their expressions).
#[derive(Debug, Clone)]
enum Expr {
    Channel(usize),
    Number(f64),
    Neg(Box<Expr>),
    Binary(Op, Box<Expr>, Box<Expr>),
    Power(Box<Expr>, i32),
    Call(Func, Box<Expr>),
    Lag(Box<Expr>, usize),
}

impl Expr {
    /// The source columns the expression reads, appended to `into`.
    fn columns(&self, into: &mut Vec<usize>) {
        match self {
            Expr::Channel(c) => into.push(*c),
            Expr::Number(_) => {}
            Expr::Neg(e) | Expr::Power(e, _) | Expr::Call(_, e) | Expr::Lag(e, _) => {
                e.columns(into)
            }
            Expr::Binary(_, a, b) => {
                a.columns(into);
                b.columns(into);
            }
        }
    }

    /// Samples the output lags behind the input (one per nested `diff` or `gradient`).
    fn delay(&self) -> usize {
        match self {
            Expr::Channel(_) | Expr::Number(_) => 0,
            Expr::Neg(e) | Expr::Power(e, _) | Expr::Lag(e, _) => e.delay(),
            Expr::Call(f, e) => e.delay() + usize::from(matches!(f, Func::Diff | Func::Gradient)),
            Expr::Binary(_, a, b) => a.delay().max(b.delay()),
        }
    }
}

/// What names mean while a definition is parsed.
struct Scope<'a> {
    source: &'a [String],
    derived: &'a [(String, Expr)],
}

impl Scope<'_> {
    fn lookup(&self, name: &str) -> Option<Expr> {
        if let Some(c) = self.source.iter().position(|n| n == name) {
            return Some(Expr::Channel(c));
        }
        self.derived
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, e)| e.clone())
    }

    fn names(&self) -> String {
        self.source
            .iter()
            .chain(self.derived.iter().map(|(n, _)| n))
            .map(String::as_str)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

struct Parser<'a> {
    text: &'a str,
    tokens: Vec<Located>,
    at: usize,
    scope: Scope<'a>,
    /// Position of the first function that needs the sampling rate.
    needs_rate: Option<(usize, Func)>,
}

impl Parser<'_> {
    fn peek(&self) -> &Token {
        &self.tokens[self.at].0
    }

    fn position(&self) -> usize {
        self.tokens[self.at].1
    }

    fn bump(&mut self) -> Located {
        let token = self.tokens[self.at].clone();
        if self.at + 1 < self.tokens.len() {
            self.at += 1;
        }
        token
    }

    fn error<T>(&self, position: usize, message: impl Into<String>) -> PResult<T> {
        Err(DeriveError::new(self.text, position, message))
    }

    fn eat(&mut self, symbol: char) -> bool {
        if *self.peek() == Token::Symbol(symbol) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn expr(&mut self) -> PResult<Expr> {
        let mut left = self.term()?;
        loop {
            let op = match self.peek() {
                Token::Symbol('+') => Op::Add,
                Token::Symbol('-') => Op::Sub,
                _ => return Ok(left),
            };
            self.bump();
            let right = self.term()?;
            left = Expr::Binary(op, Box::new(left), Box::new(right));
        }
    }

    fn term(&mut self) -> PResult<Expr> {
        let mut left = self.unary()?;
        loop {
            let op = match self.peek() {
                Token::Symbol('*') => Op::Mul,
                Token::Symbol('/') => Op::Div,
                _ => return Ok(left),
            };
            self.bump();
            let right = self.unary()?;
            left = Expr::Binary(op, Box::new(left), Box::new(right));
        }
    }

    fn unary(&mut self) -> PResult<Expr> {
        if self.eat('-') {
            return Ok(Expr::Neg(Box::new(self.unary()?)));
        }
        let base = self.primary()?;
        if self.eat('^') {
            let exponent = self.exponent()?;
            return Ok(Expr::Power(Box::new(base), exponent));
        }
        Ok(base)
    }

    /// A whole-number exponent, `-`-signed or in parentheses, and the exponents above it.
    fn exponent(&mut self) -> PResult<i32> {
        let start = self.position();
        let parenthesised = self.eat('(');
        let negative = self.eat('-');
        let position = self.position();
        let value = match self.bump().0 {
            Token::Number { whole: Some(n), .. } => n,
            Token::Number { value, .. } => {
                let hint = if value == 0.5 { " (use sqrt)" } else { "" };
                return self.error(
                    position,
                    format!(
                        "the exponent of '^' must be a whole number written without a point or exponent, got {value}{hint}"
                    ),
                );
            }
            _ => {
                return self.error(
                    position,
                    "the exponent of '^' must be a whole number (an integer literal)",
                )
            }
        };
        if parenthesised && !self.eat(')') {
            return self.error(
                self.position(),
                format!("expected ')' to close the '(' at position {start}"),
            );
        }
        let too_large = || DeriveError::new(self.text, start, "the exponent is too large");
        let mut value = i32::try_from(value).map_err(|_| too_large())?;
        if negative {
            value = -value;
        }
        if *self.peek() == Token::Symbol('^') {
            let position = self.position();
            self.bump();
            let above = self.exponent()?;
            let Ok(above) = u32::try_from(above) else {
                return self.error(
                    position,
                    format!(
                        "the exponent {value}^{above} is not a whole number, as the exponent of '^' must be"
                    ),
                );
            };
            value = value.checked_pow(above).ok_or_else(too_large)?;
        }
        Ok(value)
    }

    fn primary(&mut self) -> PResult<Expr> {
        let position = self.position();
        match self.bump().0 {
            Token::Number { value, .. } => Ok(Expr::Number(value)),
            Token::Symbol('(') => {
                let inner = self.expr()?;
                if !self.eat(')') {
                    return self.error(
                        self.position(),
                        format!("expected ')' to close the '(' at position {position}"),
                    );
                }
                Ok(inner)
            }
            Token::Name(name) if *self.peek() == Token::Symbol('(') => self.call(&name, position),
            Token::Name(name) => match self.scope.lookup(&name) {
                Some(expr) => Ok(expr),
                None => {
                    let hint = if name.contains('/') {
                        " ('/' inside a name is part of it: divide with spaces, 'a / b')"
                    } else {
                        ""
                    };
                    self.error(
                        position,
                        format!(
                            "unknown channel '{name}' (channels: {}){hint}",
                            self.scope.names()
                        ),
                    )
                }
            },
            _ => self.error(position, "expected a number, a channel or '('"),
        }
    }

    fn call(&mut self, name: &str, position: usize) -> PResult<Expr> {
        let func = match name {
            "abs" => Some(Func::Abs),
            "sign" => Some(Func::Sign),
            "sqrt" => Some(Func::Sqrt),
            "diff" => Some(Func::Diff),
            "gradient" => Some(Func::Gradient),
            "integral" => Some(Func::Integral),
            "lag" => None,
            _ => {
                return self.error(
                    position,
                    format!("unknown function '{name}' (functions: {FUNCTIONS})"),
                )
            }
        };
        let open = self.position();
        self.bump(); // '('
        let (usage, wanted) = match func {
            Some(f) => (format!("{}(x)", f.name()), 1),
            None => ("lag(x, k)".to_string(), 2),
        };
        let arity = |got: usize| {
            DeriveError::new(
                self.text,
                position,
                format!(
                    "{name} takes {wanted} argument{} ({usage}), got {got}",
                    if wanted == 1 { "" } else { "s" }
                ),
            )
        };
        if *self.peek() == Token::Symbol(')') {
            return Err(arity(0));
        }
        let argument = self.expr()?;
        let mut got = 1;
        let mut samples = None;
        while self.eat(',') {
            got += 1;
            if func.is_none() && got == 2 {
                let at = self.position();
                match self.bump().0 {
                    Token::Number { whole: Some(k), .. } if k >= 0 => samples = Some(k),
                    _ => {
                        return self.error(
                            at,
                            "the lag k of lag(x, k) must be a non-negative whole number of samples",
                        )
                    }
                }
            } else {
                self.expr()?;
            }
        }
        if !self.eat(')') {
            return self.error(
                self.position(),
                format!("expected ',' or ')' to close the '(' at position {open}"),
            );
        }
        if got != wanted {
            return Err(arity(got));
        }
        let argument = Box::new(argument);
        Ok(match func {
            Some(f) => {
                if matches!(f, Func::Diff | Func::Gradient | Func::Integral)
                    && self.needs_rate.is_none()
                {
                    self.needs_rate = Some((position, f));
                }
                Expr::Call(f, argument)
            }
            None => {
                let k = samples.expect("two arguments");
                let k = usize::try_from(k)
                    .map_err(|_| DeriveError::new(self.text, position, "the lag is too large"))?;
                Expr::Lag(argument, k)
            }
        })
    }
}

type PResult<T> = std::result::Result<T, DeriveError>;

/// One parsed definition.
#[derive(Debug, Clone)]
struct Definition {
    name: String,
    text: String,
    expr: Expr,
}

/// Parse `text` (`NAME=EXPR`) with the names of `scope`.
fn parse_definition(text: &str, scope: Scope<'_>) -> PResult<(Definition, Option<(usize, Func)>)> {
    let tokens = lex(text)?;
    let mut parser = Parser {
        text,
        tokens,
        at: 0,
        scope,
        needs_rate: None,
    };
    let (name, position) = match parser.bump() {
        (Token::Name(name), position) => (name, position),
        (_, position) => {
            return parser.error(
                position,
                "expected NAME=EXPR: the name of the derived channel first",
            )
        }
    };
    if parser.scope.lookup(&name).is_some() {
        let what = if parser.scope.source.contains(&name) {
            "a channel of the record"
        } else {
            "an earlier derived channel"
        };
        return parser.error(
            position,
            format!("'{name}' is already {what}: give the derived channel another name"),
        );
    }
    if !parser.eat('=') {
        return parser.error(parser.position(), "expected '=' after the name");
    }
    let expr = parser.expr()?;
    if *parser.peek() != Token::End {
        return parser.error(
            parser.position(),
            "expected an operator (+ - * / ^) or the end of the expression",
        );
    }
    let needs_rate = parser.needs_rate;
    Ok((
        Definition {
            name,
            text: text.to_string(),
            expr,
        },
        needs_rate,
    ))
}

// ---------------------------------------------------------------------------------------
// Evaluation

/// `x^n` by squaring and multiplying from the lowest bit of `|n|` (so `x^2 = x*x` and
/// `x^3 = (x*x)*x`), and `1/x^|n|` for negative `n`.
fn power(x: f64, n: i32) -> f64 {
    let mut bits = n.unsigned_abs();
    let mut result: Option<f64> = None;
    let mut base = x;
    while bits > 0 {
        if bits & 1 == 1 {
            result = Some(match result {
                Some(r) => r * base,
                None => base,
            });
        }
        bits >>= 1;
        if bits > 0 {
            base *= base;
        }
    }
    let magnitude = result.unwrap_or(1.0);
    if n < 0 {
        1.0 / magnitude
    } else {
        magnitude
    }
}

/// numpy's sign: 1 above 0, −1 below, 0 at ±0 (NaN stays NaN).
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        x
    }
}

/// A streaming evaluator of an [`Expr`]: fed the source's rows in order, it appends its
/// output samples in order, as many as it has inputs for; [`finish`](Node::finish) appends
/// the rest. Over a whole record it gives exactly one output per row.
enum Node {
    Channel(usize),
    Number(f64),
    Neg(Box<Node>, Vec<f64>),
    Power(Box<Node>, i32, Vec<f64>),
    Pointwise(Func, Box<Node>, Vec<f64>),
    Binary {
        op: Op,
        left: Box<Node>,
        right: Box<Node>,
        left_queue: VecDeque<f64>,
        right_queue: VecDeque<f64>,
        scratch: Vec<f64>,
    },
    Diff {
        inner: Box<Node>,
        fs: f64,
        previous: Option<f64>,
        last: Option<f64>,
        scratch: Vec<f64>,
    },
    Gradient {
        inner: Box<Node>,
        h: f64,
        /// The last two inputs, older first.
        before: Option<f64>,
        previous: Option<f64>,
        scratch: Vec<f64>,
    },
    Integral {
        inner: Box<Node>,
        h: f64,
        previous: Option<f64>,
        sum: Option<f64>,
        scratch: Vec<f64>,
    },
    Lag {
        inner: Box<Node>,
        k: usize,
        first: Option<f64>,
        history: VecDeque<f64>,
        scratch: Vec<f64>,
    },
}

impl Node {
    fn build(expr: &Expr, fs: f64) -> Node {
        let child = |e: &Expr| Box::new(Node::build(e, fs));
        match expr {
            Expr::Channel(c) => Node::Channel(*c),
            Expr::Number(v) => Node::Number(*v),
            Expr::Neg(e) => Node::Neg(child(e), Vec::new()),
            Expr::Power(e, n) => Node::Power(child(e), *n, Vec::new()),
            Expr::Binary(op, a, b) => Node::Binary {
                op: *op,
                left: child(a),
                right: child(b),
                left_queue: VecDeque::new(),
                right_queue: VecDeque::new(),
                scratch: Vec::new(),
            },
            Expr::Call(Func::Diff, e) => Node::Diff {
                inner: child(e),
                fs,
                previous: None,
                last: None,
                scratch: Vec::new(),
            },
            Expr::Call(Func::Gradient, e) => Node::Gradient {
                inner: child(e),
                h: 1.0 / fs,
                before: None,
                previous: None,
                scratch: Vec::new(),
            },
            Expr::Call(Func::Integral, e) => Node::Integral {
                inner: child(e),
                h: 1.0 / fs,
                previous: None,
                sum: None,
                scratch: Vec::new(),
            },
            Expr::Call(f, e) => Node::Pointwise(*f, child(e), Vec::new()),
            Expr::Lag(e, k) => Node::Lag {
                inner: child(e),
                k: *k,
                first: None,
                history: VecDeque::with_capacity(k + 1),
                scratch: Vec::new(),
            },
        }
    }

    /// Feed the next `rows` rows (`columns[c]`, the source's columns) and append the
    /// outputs now known to `out`.
    fn feed(&mut self, columns: &[&[f64]], rows: usize, out: &mut Vec<f64>) {
        match self {
            Node::Channel(c) => out.extend_from_slice(columns[*c]),
            Node::Number(v) => out.extend(std::iter::repeat_n(*v, rows)),
            Node::Binary {
                op,
                left,
                right,
                left_queue,
                right_queue,
                scratch,
            } => {
                scratch.clear();
                left.feed(columns, rows, scratch);
                left_queue.extend(scratch.drain(..));
                right.feed(columns, rows, scratch);
                right_queue.extend(scratch.drain(..));
                pair(*op, left_queue, right_queue, out);
            }
            _ => {
                let mut input = self.take_scratch();
                self.inner_mut().feed(columns, rows, &mut input);
                self.consume(&input, out);
                self.put_scratch(input);
            }
        }
    }

    /// Append the outputs still due at the end of the record.
    fn finish(&mut self, out: &mut Vec<f64>) {
        match self {
            Node::Channel(_) | Node::Number(_) => {}
            Node::Binary {
                op,
                left,
                right,
                left_queue,
                right_queue,
                scratch,
            } => {
                scratch.clear();
                left.finish(scratch);
                left_queue.extend(scratch.drain(..));
                right.finish(scratch);
                right_queue.extend(scratch.drain(..));
                pair(*op, left_queue, right_queue, out);
                debug_assert!(left_queue.is_empty() && right_queue.is_empty());
            }
            _ => {
                let mut input = self.take_scratch();
                self.inner_mut().finish(&mut input);
                self.consume(&input, out);
                self.put_scratch(input);
                self.end(out);
            }
        }
    }

    /// The scratch of a one-input node, emptied (taken out while its input is fed).
    fn take_scratch(&mut self) -> Vec<f64> {
        let mut scratch = std::mem::take(self.scratch_mut());
        scratch.clear();
        scratch
    }

    fn put_scratch(&mut self, storage: Vec<f64>) {
        *self.scratch_mut() = storage;
    }

    fn scratch_mut(&mut self) -> &mut Vec<f64> {
        match self {
            Node::Neg(_, s) | Node::Power(_, _, s) | Node::Pointwise(_, _, s) => s,
            Node::Diff { scratch, .. }
            | Node::Gradient { scratch, .. }
            | Node::Integral { scratch, .. }
            | Node::Lag { scratch, .. } => scratch,
            Node::Channel(_) | Node::Number(_) | Node::Binary { .. } => {
                unreachable!("not a one-input node")
            }
        }
    }

    /// The input of a one-input node.
    fn inner_mut(&mut self) -> &mut Node {
        match self {
            Node::Neg(inner, _)
            | Node::Power(inner, _, _)
            | Node::Pointwise(_, inner, _)
            | Node::Diff { inner, .. }
            | Node::Gradient { inner, .. }
            | Node::Integral { inner, .. }
            | Node::Lag { inner, .. } => inner,
            Node::Channel(_) | Node::Number(_) | Node::Binary { .. } => {
                unreachable!("not a one-input node")
            }
        }
    }

    /// Turn the inner node's next outputs `input` into this node's outputs.
    fn consume(&mut self, input: &[f64], out: &mut Vec<f64>) {
        match self {
            Node::Neg(..) => out.extend(input.iter().map(|&x| -x)),
            Node::Power(_, n, _) => {
                let n = *n;
                out.extend(input.iter().map(|&x| power(x, n)));
            }
            Node::Pointwise(f, _, _) => match f {
                Func::Abs => out.extend(input.iter().map(|&x| x.abs())),
                Func::Sign => out.extend(input.iter().map(|&x| sign(x))),
                Func::Sqrt => out.extend(input.iter().map(|&x| x.sqrt())),
                _ => unreachable!("not pointwise"),
            },
            Node::Diff {
                fs, previous, last, ..
            } => {
                for &x in input {
                    if let Some(p) = *previous {
                        let d = (x - p) * *fs;
                        out.push(d);
                        *last = Some(d);
                    }
                    *previous = Some(x);
                }
            }
            Node::Gradient {
                h,
                before,
                previous,
                ..
            } => {
                for &x in input {
                    match (*before, *previous) {
                        (None, Some(p)) => out.push((x - p) / *h),
                        (Some(b), Some(_)) => out.push((x - b) / (2.0 * *h)),
                        _ => {}
                    }
                    *before = *previous;
                    *previous = Some(x);
                }
            }
            Node::Integral {
                h, previous, sum, ..
            } => {
                for &x in input {
                    let y = match (*previous, *sum) {
                        (None, _) => 0.0,
                        // The first step is the increment itself (as numpy's cumsum).
                        (Some(p), None) => *h * (x + p) / 2.0,
                        (Some(p), Some(s)) => s + *h * (x + p) / 2.0,
                    };
                    if previous.is_some() {
                        *sum = Some(y);
                    }
                    out.push(y);
                    *previous = Some(x);
                }
            }
            Node::Lag {
                k, first, history, ..
            } => {
                for &x in input {
                    let first = *first.get_or_insert(x);
                    history.push_back(x);
                    if history.len() > *k {
                        out.push(history.pop_front().expect("k + 1 samples"));
                    } else {
                        out.push(first);
                    }
                }
            }
            Node::Channel(_) | Node::Number(_) | Node::Binary { .. } => {
                unreachable!("not a one-input node")
            }
        }
    }

    /// The end rules: what a look-ahead node gives for the last sample.
    fn end(&mut self, out: &mut Vec<f64>) {
        match self {
            // The last difference again; none for one sample.
            Node::Diff {
                previous: Some(_),
                last,
                ..
            } => out.push(last.unwrap_or(0.0)),
            Node::Gradient {
                h,
                before,
                previous,
                ..
            } => match (*before, *previous) {
                (Some(b), Some(p)) => out.push((p - b) / *h),
                (None, Some(_)) => out.push(0.0),
                _ => {}
            },
            _ => {}
        }
    }
}

/// Pair up the queued outputs of a binary node's two inputs.
fn pair(op: Op, left: &mut VecDeque<f64>, right: &mut VecDeque<f64>, out: &mut Vec<f64>) {
    let pairs = left.len().min(right.len());
    out.extend(
        left.drain(..pairs)
            .zip(right.drain(..pairs))
            .map(|(a, b)| match op {
                Op::Add => a + b,
                Op::Sub => a - b,
                Op::Mul => a * b,
                Op::Div => a / b,
            }),
    );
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn powers_multiply_in_the_documented_order() {
        for x in [1.1_f64, -0.3, 7.25e-3, 123.456] {
            assert_eq!(power(x, 0), 1.0);
            assert_eq!(power(x, 1), x);
            assert_eq!(power(x, 2), x * x);
            assert_eq!(power(x, 3), x * x * x);
            assert_eq!(power(x, 5), x * ((x * x) * (x * x)));
            assert_eq!(power(x, 6), (x * x) * ((x * x) * (x * x)));
            assert_eq!(power(x, -3), 1.0 / (x * x * x));
        }
        assert_eq!(power(0.0, 0), 1.0);
    }

    #[test]
    fn sign_is_numpys() {
        assert_eq!(sign(-0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!([sign(-2.5), sign(0.0), sign(3.0)], [-1.0, 0.0, 1.0]);
        assert!(sign(f64::NAN).is_nan());
    }

    #[test]
    fn numbers_lex_as_rust_and_python_read_them() {
        let tokens = lex("1e-3 .5 2. 7 1E+2").unwrap();
        let values: Vec<(f64, Option<i64>)> = tokens
            .iter()
            .filter_map(|(t, _)| match t {
                Token::Number { value, whole } => Some((*value, *whole)),
                _ => None,
            })
            .collect();
        assert_eq!(
            values,
            [
                (1e-3, None),
                (0.5, None),
                (2.0, None),
                (7.0, Some(7)),
                (100.0, None)
            ]
        );
        // `e` without digits after it ends the number: `2e` is 2 then the name `e`.
        let tokens = lex("2e").unwrap();
        assert_eq!(tokens[1].0, Token::Name("e".into()));
    }
}
