//! Evaluation: each parsed expression as a streaming evaluator, fed the rows in order.

use super::parse::{Expr, Func, Op};
use std::collections::VecDeque;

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
pub(super) enum Node {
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
    pub(super) fn build(expr: &Expr, fs: f64) -> Node {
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
                // Grown as samples arrive, up to `k + 1`: a lag longer than the record holds
                // the record's samples, never room for `k` reserved from the option alone.
                history: VecDeque::new(),
                scratch: Vec::new(),
            },
        }
    }

    /// Feed the next `rows` rows (`columns[c]`, the source's columns) and append the
    /// outputs now known to `out`.
    pub(super) fn feed(&mut self, columns: &[&[f64]], rows: usize, out: &mut Vec<f64>) {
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
    pub(super) fn finish(&mut self, out: &mut Vec<f64>) {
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
}
