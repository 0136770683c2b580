#!/usr/bin/env python3
"""`spectral frf` against a user's script: pandas.read_csv, then pyFRF's H1 and coherence.

Usage (from the workspace root; needs numpy, scipy, pandas and pyFRF, the PyPI package
`pyfrf`; numpy's OpenBLAS choosing its own kernel, as on a user's machine):

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \\
        python3 benches/compare/frf.py [--runs 5] [--binary target/release/spectral] [--keep DIR]

The record: 2 inputs and 2 outputs (each a filter of both inputs, with noise), 2^20 samples
at 10 kHz, written by pandas' `to_csv()` with its default float format (the shortest
round trip: 16-17 significant digits) and a `time_s` column. Both sides estimate H1 (the
MIMO `G_xx⁻¹·G_xy`) and the multiple coherence of each output with nperseg 4096, half
overlap, a periodic Hann window and constant detrending; pyFRF's Hann window is made
periodic (scipy's `get_window('hann', n)`, as `spectral` and `scipy.signal.csd` use), and
the script checks that the two agree to 1e-9 before it times them. The two sides take
turns in each round; medians of RUNS rounds after a warm-up round, the load average printed.
"""

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import compare  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.signal  # noqa: E402

FS = 10000.0
ROWS = 1 << 20
NPERSEG = 4096


def write_record(path):
    rng = np.random.default_rng(25)
    x1 = rng.standard_normal(ROWS)
    x2 = 0.6 * x1 + rng.standard_normal(ROWS)
    y1 = scipy.signal.lfilter([1.0, 0.5], [1.0], x1) + scipy.signal.lfilter([-0.3, 0.2], [1.0, -0.4], x2)
    y2 = scipy.signal.lfilter([0.2, -0.7], [1.0], x1) + scipy.signal.lfilter([0.9], [1.0, 0.5], x2)
    y1 += 0.3 * rng.standard_normal(ROWS)
    y2 += 0.3 * rng.standard_normal(ROWS)
    frame = pd.DataFrame({"time_s": np.arange(ROWS) / FS, "x1": x1, "x2": x2, "y1": y1, "y2": y2})
    frame.to_csv(path, index=False)


def periodic_frf_class():
    import pyFRF

    class PeriodicFRF(pyFRF.FRF):
        """pyFRF with the periodic Hann window of scipy.signal.csd (its own is symmetric)."""

        def _get_window_sub(self, length, window="none"):
            if window.split(":")[0] in ("hann", "hanning"):
                w = scipy.signal.get_window("hann", length)
                return w, 2 / np.sum(w)
            return super()._get_window_sub(length, window)

    return PeriodicFRF


def users_script(path, frf_class):
    frame = pd.read_csv(path)
    exc = frame[["x1", "x2"]].to_numpy().T[None]
    resp = frame[["y1", "y2"]].to_numpy().T[None]
    frf = frf_class(int(FS), exc=exc, resp=resp, exc_type="f", resp_type="d", window="hann",
                    nperseg=NPERSEG, noverlap=NPERSEG // 2, fft_len=NPERSEG)
    return frf.get_H1(), frf.get_coherence()


def check_agreement(binary, path, out, frf_class):
    subprocess.run([str(binary), "frf", str(path), "--inputs", "x1,x2", "--outputs", "y1,y2",
                    "--nperseg", str(NPERSEG), "-o", str(out)], check=True,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ours = pd.read_csv(out)
    h1, coherence = users_script(path, frf_class)
    worst = 0.0
    for j, y in enumerate(["y1", "y2"]):
        for i, x in enumerate(["x1", "x2"]):
            h = ours[f"{y}/{x}_re"].to_numpy() + 1j * ours[f"{y}/{x}_im"].to_numpy()
            theirs = h1[j, i]
            worst = max(worst, np.max(np.abs(h[1:] - theirs[1:]) / np.abs(theirs[1:])))
        c = ours[f"coherence_{y}"].to_numpy()
        worst = max(worst, np.max(np.abs(c[1:] - np.real(coherence[j][1:]))))
    if not worst < 1e-9:
        raise SystemExit(f"the two H1 estimates differ by {worst:.3g} (relative): not comparable")
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--binary", default="target/release/spectral")
    parser.add_argument("--keep", help="keep the generated files in this directory")
    args = parser.parse_args()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="miso-frf-"))
    work.mkdir(parents=True, exist_ok=True)
    path = work / "frf_2x2.csv"
    if not path.exists():
        write_record(path)
    frf_class = periodic_frf_class()
    out = work / "frf_out.csv"
    worst = check_agreement(args.binary, path, out, frf_class)
    command = [str(args.binary), "frf", str(path), "--inputs", "x1,x2", "--outputs", "y1,y2",
               "--nperseg", str(NPERSEG), "-o", str(out)]
    sides = [lambda: subprocess.run(command, check=True, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL),
             lambda: users_script(path, frf_class)]
    before = os.getloadavg()[0]
    for side in sides:
        side()
    ours, theirs = compare.median_times(sides, args.runs)
    print(f"file {path.stat().st_size / 1e6:.0f} MB; H1 and coherence agree to {worst:.2g}")
    print(f"| spectral frf 2x2, 2^20 rows, 17-digit CSV | {ours:.3f} s | pandas + pyFRF "
          f"{theirs:.3f} s | {theirs / ours:.2f}x | load {before:.1f} / {os.getloadavg()[0]:.1f} |")


if __name__ == "__main__":
    main()
