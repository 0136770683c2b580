//! The expression language's parser: a definition's tokens, then `NAME=EXPR` parsed
//! into an [`Expr`] with the names in scope.

use super::{is_name_char, DeriveError};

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
pub(super) enum Func {
    Abs,
    Sign,
    Sqrt,
    Diff,
    Gradient,
    Integral,
}

impl Func {
    pub(super) fn name(self) -> &'static str {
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
pub(super) enum Op {
    Add,
    Sub,
    Mul,
    Div,
}

/// A parsed expression; channels are source columns (earlier derived channels are
/// substituted by their expressions).
#[derive(Debug, Clone)]
pub(super) enum Expr {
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
    pub(super) fn columns(&self, into: &mut Vec<usize>) {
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
    pub(super) fn delay(&self) -> usize {
        match self {
            Expr::Channel(_) | Expr::Number(_) => 0,
            Expr::Neg(e) | Expr::Power(e, _) | Expr::Lag(e, _) => e.delay(),
            Expr::Call(f, e) => e.delay() + usize::from(matches!(f, Func::Diff | Func::Gradient)),
            Expr::Binary(_, a, b) => a.delay().max(b.delay()),
        }
    }
}

/// What names mean while a definition is parsed.
pub(super) struct Scope<'a> {
    pub(super) source: &'a [String],
    pub(super) derived: &'a [(String, Expr)],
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
pub(super) struct Definition {
    pub(super) name: String,
    pub(super) text: String,
    pub(super) expr: Expr,
}

/// Parse `text` (`NAME=EXPR`) with the names of `scope`.
pub(super) fn parse_definition(
    text: &str,
    scope: Scope<'_>,
) -> PResult<(Definition, Option<(usize, Func)>)> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
