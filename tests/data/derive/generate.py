"""Reference values for the derived channels (crates/records/src/derive/).

Writes, next to this script:

* input.csv: time_s (fs = 500 Hz) and five channels, two of them with names that need
  quoting or hold '/': `accel x` and force/left;
* expressions.txt: the definitions the Rust test gives `Derived`, one a line, each with
  the tolerance in units in the last place (0: bit for bit), tab-separated;
* reference.csv: time_s and the derived channels as numpy and scipy compute them, in
  shortest round-trip digits (Python's repr), plus the nonlinear shorthand
  x:square,x:cube,x:abs-square.

The numpy expressions use the same arithmetic order as the Rust evaluator, so they agree
bit for bit, except numpy's `x**n` for n other than 2 and -1, which calls the C library's
pow (one rounding) where the evaluator multiplies (one rounding per product): those
columns are given a tolerance of 4 ulp (a product of three factors is within 2 ulp of the
exact cube, pow within 1).

Run with a Python that has numpy and scipy: python generate.py
"""

import os

import numpy as np
from scipy.integrate import cumulative_trapezoid

HERE = os.path.dirname(os.path.abspath(__file__))
FS = 500.0
H = 1.0 / FS
ROWS = 1000

rng = np.random.default_rng(20240611)
k = np.arange(ROWS)
t = k / FS
columns = {
    "time_s": t,
    "x": np.round(np.sin(2 * np.pi * 7.0 * t) + 0.3 * rng.standard_normal(ROWS), 6),
    "y": np.round(rng.standard_normal(ROWS), 5),
    # Whole numbers, so that sign() meets exact zeros.
    "z": rng.integers(-2, 3, ROWS).astype(float),
    "accel x": np.round(2.0 * np.cos(2 * np.pi * 3.0 * t) + rng.standard_normal(ROWS), 4),
    "force/left": np.round(10.0 + rng.standard_normal(ROWS), 3),
}
x, y, z = columns["x"], columns["y"], columns["z"]
accel, force = columns["accel x"], columns["force/left"]


def diff(a):
    """Forward difference times fs; the last sample repeats the last difference."""
    d = np.diff(a) * FS
    return np.append(d, d[-1])


def gradient(a):
    return np.gradient(a, H)


def integral(a):
    return cumulative_trapezoid(a, dx=H, initial=0)


def lag(a, n):
    """a[k - n], holding a[0] for k < n."""
    if n == 0:
        return a.copy()
    return np.concatenate([np.full(n, a[0]), a[:-n]])


dx = diff(x)
ix = integral(x)
# (tolerance in ulp, definition, values)
derived = [
    (0, "dx=diff(x)", dx),
    (0, "gx=gradient(x)", gradient(x)),
    (0, "ix=integral(x)", ix),
    (0, "x2=x^2", x**2),
    (4, "x3=x^3", x**3),
    (0, "inv=(abs(y) + 1)^-1", (np.abs(y) + 1) ** -1),
    (4, "inv2=(abs(y) + 1)^(-2)", (np.abs(y) + 1) ** -2),
    (0, "ay=abs(y)", np.abs(y)),
    (0, "sz=sign(z)", np.sign(z)),
    (0, "sq=sqrt(abs(y))", np.sqrt(np.abs(y))),
    (0, "l3=lag(x, 3)", lag(x, 3)),
    (0, "l0=lag(y,0)", lag(y, 0)),
    (0, "ddx=diff(diff(x))", diff(diff(x))),
    (4, "adx3=abs(diff(x))^3", np.abs(dx) ** 3),
    # z / 4 needs its spaces: z/4 would name a channel.
    (0, "poly=-x^2 + 2*y - z / 4", -(x**2) + 2 * y - z / 4),
    (0, "comb=(x + `accel x`) * force/left / 2", (x + accel) * force / 2),
    (0, '`accel sq`="accel x" * `accel x`', accel * accel),
    (0, "pw=2^2^3 * x - (-x)^2", 256.0 * x - (-x) ** 2),
    (0, "vv=gradient(dx) + ix * 1e-3", gradient(dx) + ix * 1e-3),
    (0, "gi=integral(gradient(x))", integral(gradient(x))),
    (0, "lagdiff=lag(diff(x), 5) - diff(lag(x, 5))", lag(dx, 5) - diff(lag(x, 5))),
    (0, "dd=diff(sign(z)*sqrt(abs(x))) / (1 + y^2)",
     diff(np.sign(z) * np.sqrt(np.abs(x))) / (1 + y**2)),
]
shorthand = [
    ("x_square", x**2),
    ("x_cube", x**3),
    ("x_abs_square", x * np.abs(x)),
]


def name_of(definition):
    name = definition.split("=", 1)[0]
    return name.strip("`\"")


def write_csv(path, table):
    names = list(table)
    with open(path, "w", newline="\n") as out:
        out.write(",".join(f'"{n}"' if " " in n else n for n in names) + "\n")
        for row in range(ROWS):
            out.write(",".join(repr(float(table[n][row])) for n in names) + "\n")


write_csv(os.path.join(HERE, "input.csv"), columns)
reference = {"time_s": t}
for _, definition, values in derived:
    reference[name_of(definition)] = values
for name, values in shorthand:
    reference[name] = values
write_csv(os.path.join(HERE, "reference.csv"), reference)
with open(os.path.join(HERE, "expressions.txt"), "w", newline="\n") as out:
    for ulps, definition, _ in derived:
        out.write(f"{ulps}\t{definition}\n")
