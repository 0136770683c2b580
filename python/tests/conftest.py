"""Shared fixtures: the repository's test data and the `spectral` binary.

The CLI-equality tests run the `spectral` binary. It is found, in this order, at
``$MISO_SPECTRAL_BIN``, then at ``target/release/spectral`` and ``target/debug/spectral``
under ``$CARGO_TARGET_DIR`` and under the repository root. CI builds it before pytest
(``cargo build --release`` at the root) and exports ``MISO_SPECTRAL_BIN``. A missing binary
fails those tests (it never skips them).
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"


def read_csv(path):
    """A CSV read to the exact doubles its text rounds to."""
    if int(pd.__version__.split(".")[0]) >= 3:
        return pd.read_csv(path)  # exact by default
    return pd.read_csv(path, float_precision="round_trip")


def _binary_candidates():
    if os.environ.get("MISO_SPECTRAL_BIN"):
        yield Path(os.environ["MISO_SPECTRAL_BIN"])
        return
    roots = []
    if os.environ.get("CARGO_TARGET_DIR"):
        roots.append(Path(os.environ["CARGO_TARGET_DIR"]))
    roots.append(REPO / "target")
    for root in roots:
        for profile in ("release", "debug"):
            yield root / profile / "spectral"


@pytest.fixture(scope="session")
def spectral_bin():
    tried = []
    for candidate in _binary_candidates():
        if not candidate.is_absolute():
            candidate = REPO / candidate
        tried.append(str(candidate))
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    pytest.fail(
        "the spectral binary was not found (tried "
        + ", ".join(tried)
        + "): build it with `cargo build --release` at the repository root, or set "
        "MISO_SPECTRAL_BIN"
    )


class Cli:
    """Runs `spectral`; `coherence` returns the CSV it writes as a DataFrame."""

    def __init__(self, binary, tmp_path):
        self.binary = binary
        self.tmp_path = tmp_path

    def run(self, *args):
        return subprocess.run(
            [str(self.binary), *map(str, args)], capture_output=True, text=True, cwd=self.tmp_path
        )

    def coherence(self, path, *args):
        out = self.tmp_path / "cli.csv"
        run = self.run("coherence", path, *args, "-o", out)
        assert run.returncode == 0, run.stderr
        return read_csv(out)

    def error(self, *args):
        """The one-line message of a failing run, without `spectral: error: `."""
        run = self.run(*args)
        assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
        line = run.stderr.strip()
        assert "\n" not in line, line
        prefix = "spectral: error: "
        assert line.startswith(prefix), line
        return line[len(prefix):]


@pytest.fixture
def cli(spectral_bin, tmp_path):
    return Cli(spectral_bin, tmp_path)


def assert_same_bits(a, b, what=""):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (what, a.shape, b.shape)
    assert a.dtype == b.dtype, (what, a.dtype, b.dtype)
    same = (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind in "fc" else a == b
    if not np.all(same):
        bad = np.argwhere(~same)[0]
        raise AssertionError(f"{what}: first difference at {tuple(bad)}: {a[tuple(bad)]!r} vs {b[tuple(bad)]!r}")


def assert_same_frame(got, want):
    assert list(got.columns) == list(want.columns)
    for name in want.columns:
        assert_same_bits(got[name].to_numpy(), want[name].to_numpy(), name)


def assert_round_off_frame(got, want, rtol=1e-12):
    """Equal to round-off: what two channel orders of one estimate give, since the products
    (which may fuse multiplies with adds) sum each pair in the order its channels stand."""
    assert list(got.columns) == list(want.columns)
    for name in want.columns:
        a, b = got[name].to_numpy(dtype=float), want[name].to_numpy(dtype=float)
        scale = np.maximum(np.abs(a), np.abs(b))
        close = (np.abs(a - b) <= rtol * scale) | (np.isnan(a) & np.isnan(b))
        assert np.all(close), (name, a[~close][:3], b[~close][:3])


def correlated(rows, channels=4, seed=7):
    """Inputs partly made of each other and an output driven by all of them, plus noise."""
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((rows, channels))
    x = np.empty_like(white)
    x[:, 0] = white[:, 0]
    for c in range(1, channels - 1):
        x[:, c] = 0.5 * x[:, c - 1] + white[:, c]
    x[:, -1] = x[:, :-1].sum(axis=1) + 0.3 * white[:, -1]
    return x
