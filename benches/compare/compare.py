#!/usr/bin/env python3
"""Time `spectral coherence` against the two usual Python routes, on the same data, in one run.

Usage (from the workspace root):

    python3 benches/compare/compare.py [--runs 7] [--rows 524288] [--keep DIR]

It generates the reference workload (time + 4 inputs + 1 output, fs 10 kHz, 524288 rows by
default) in a temporary directory, builds the release binary and the `welch` bench, then
times, each at least five times (median reported):

* kernel, data in memory (cross-spectral matrix + ordered conditioning):
  - `spectral` (the criterion bench `welch`, group `reference`, on this very CSV, and the
    example `thread_ratio` for the thread ratio in alternating pairs),
  - the best vectorised numpy version (stride-trick framing, one rfft over all segments and
    channels, the matrix by einsum, the recursion vectorised over frequency),
  - the scipy route (one scipy.signal.csd per channel pair, then the same recursion);
* end to end, CSV file to result:
  - `spectral coherence FILE --nperseg 8192 --overlap 0.5 -o out.csv` as a process,
  - the numpy version in this process, from pandas.read_csv to the coherences,
  - the numpy version as a whole `python3` process (interpreter, imports, read, compute,
    write the result CSV).

and prints one table with the ratios pair by pair. The three end-to-end runs take turns
within each round, so that they meet the same conditions of the machine. numpy, scipy and
pandas are installed with pip when missing.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def ensure_packages():
    missing = []
    for name in ("numpy", "scipy", "pandas"):
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", *missing])


ensure_packages()

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.signal  # noqa: E402

FS = 10_000.0
NPERSEG = 8192
NOVERLAP = 4096
INPUTS = ["frame_z", "roll", "force", "torque"]
OUTPUT = "heat_flux"


def generate(path, rows, seed=1314):
    """Four correlated inputs and an output driven by all four plus noise."""
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((5, rows))
    x1 = scipy.signal.lfilter([1.0], [1.0, -0.9], white[0])
    x2 = 0.6 * x1 + scipy.signal.lfilter([0.5, 0.5], [1.0], white[1])
    x3 = 0.3 * x2 - 0.2 * x1 + white[2]
    x4 = scipy.signal.lfilter([1.0, -0.5], [1.0, -0.3], white[3]) + 0.1 * x3
    y = (
        scipy.signal.lfilter([0.2, 0.3], [1.0, -0.5], x1)
        + 0.5 * x2
        - 0.3 * np.roll(x3, 3)
        + 0.8 * x4
        + 0.2 * white[4]
    )
    frame = pd.DataFrame(
        {"time_s": np.arange(rows) / FS, INPUTS[0]: x1, INPUTS[1]: x2, INPUTS[2]: x3,
         INPUTS[3]: x4, OUTPUT: y}
    )
    frame.to_csv(path, index=False, float_format="%.9g")


# --- the two Python baselines -------------------------------------------------------------

WINDOW = scipy.signal.get_window("hann", NPERSEG)


def numpy_matrix(x, fs=FS, nperseg=NPERSEG, noverlap=NOVERLAP):
    """x: (channels, samples) -> G (bins, channels, channels), scipy.signal.csd convention."""
    step = nperseg - noverlap
    segments = (x.shape[1] - noverlap) // step
    frames = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=1)[:, ::step][:, :segments]
    frames = (frames - frames.mean(axis=-1, keepdims=True)) * WINDOW
    spectra = np.fft.rfft(frames, axis=-1)  # (channels, segments, bins)
    g = np.einsum("isk,jsk->kij", spectra.conj(), spectra, optimize=True)
    scale = np.full(g.shape[0], 2.0 / (fs * (WINDOW**2).sum() * segments))
    scale[0] /= 2
    if nperseg % 2 == 0:
        scale[-1] /= 2
    return g * scale[:, None, None]


def scipy_matrix(x, fs=FS, nperseg=NPERSEG, noverlap=NOVERLAP):
    """One scipy.signal.csd per channel pair."""
    p = x.shape[0]
    g = np.empty((nperseg // 2 + 1, p, p), dtype=complex)
    for i in range(p):
        for j in range(i, p):
            _, gij = scipy.signal.csd(x[i], x[j], fs=fs, nperseg=nperseg, noverlap=noverlap)
            g[:, i, j] = gij
            g[:, j, i] = gij.conj()
    return g


def condition(g):
    """Ordered conditioning, vectorised over frequency; inputs 0..q-1, output q."""
    q = g.shape[1] - 1
    a = g.copy()
    gyy = g[:, q, q].real
    ordinary = np.abs(g[:, :q, q]) ** 2 / (g[:, range(q), range(q)].real * gyy[:, None])
    partial = np.empty_like(ordinary)
    for r in range(q):
        pivot = a[:, r, r].real
        partial[:, r] = np.abs(a[:, r, q]) ** 2 / (pivot * a[:, q, q].real)
        l = a[:, r, r + 1:] / pivot[:, None]
        a[:, r + 1:, r + 1:] -= a[:, r + 1:, r][:, :, None] * l[:, None, :]
    multiple = 1.0 - a[:, q, q].real / gyy
    return ordinary, partial, multiple


def numpy_end_to_end(path):
    frame = pd.read_csv(path)
    x = frame[INPUTS + [OUTPUT]].to_numpy().T.copy()
    g = numpy_matrix(x)
    return g, condition(g)


WHOLE_PROCESS = f"""
import sys, numpy as np, pandas as pd
sys.path.insert(0, {str(Path(__file__).parent)!r})
import compare
g, (ordinary, partial, multiple) = compare.numpy_end_to_end(sys.argv[1])
f = np.arange(g.shape[0]) * compare.FS / compare.NPERSEG
columns = {{"frequency_hz": f, "output_psd": g[:, -1, -1].real}}
for i, name in enumerate(compare.INPUTS):
    columns["ordinary_" + name] = ordinary[:, i]
for i, name in enumerate(compare.INPUTS):
    columns["partial_" + name] = partial[:, i]
columns["multiple"] = multiple
pd.DataFrame(columns).to_csv(sys.argv[2], index=False)
"""


def median_time(function, runs):
    return median_times([function], runs)[0]


def median_times(functions, runs):
    """Median time of each function, the functions run in turn within each round.

    Interleaved, the implementations meet the same conditions of the machine: on a VM whose
    speed drifts over tens of seconds, timing one implementation after the other can put
    them in different phases.
    """
    times = [[] for _ in functions]
    for _ in range(runs):
        for function, spent in zip(functions, times):
            start = time.perf_counter()
            function()
            spent.append(time.perf_counter() - start)
    return [statistics.median(spent) for spent in times]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--rows", type=int, default=524288)
    parser.add_argument("--keep", type=Path, help="keep the workload in this directory")
    args = parser.parse_args()
    runs = max(args.runs, 5)
    root = Path(__file__).resolve().parents[2]
    work = Path(args.keep or tempfile.mkdtemp(prefix="miso-compare-"))
    work.mkdir(parents=True, exist_ok=True)
    csv = work / "reference.csv"
    if not csv.exists():
        generate(csv, args.rows)
    size_mb = csv.stat().st_size / 1e6

    subprocess.check_call(["cargo", "build", "--release", "--quiet"], cwd=root)
    binary = root / "target" / "release" / "spectral"

    # Kernel: spectral through criterion on the same CSV, median of its samples.
    env = dict(os.environ, MISO_REFERENCE_CSV=str(csv))
    subprocess.check_call(
        ["cargo", "bench", "--quiet", "--bench", "welch", "--", "reference/kernel",
         "--noplot"],
        cwd=root, env=env, stdout=subprocess.DEVNULL,
    )
    kernel = {}
    for threads in ("1", "2"):
        estimates = root / "target/criterion/reference_kernel/threads" / threads
        with open(estimates / "new" / "estimates.json") as f:
            kernel[threads] = json.load(f)["median"]["point_estimate"] * 1e-9

    # The same kernel in alternating 1-thread / all-thread pairs (see examples/thread_ratio.rs):
    # the criterion groups above run some ten seconds apart.
    paired = json.loads(subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--example", "thread_ratio", "--", "40"],
        cwd=root, env=env, check=True, capture_output=True, text=True).stdout)

    frame = pd.read_csv(csv)
    x = frame[INPUTS + [OUTPUT]].to_numpy().T.copy()
    numpy_kernel = median_time(lambda: condition(numpy_matrix(x)), runs)
    scipy_kernel = median_time(lambda: condition(scipy_matrix(x)), runs)
    # The two baselines agree with each other (and spectral agrees with scipy: see the tests).
    assert np.allclose(numpy_matrix(x), scipy_matrix(x), rtol=1e-9, atol=1e-18)

    command = [str(binary), "coherence", str(csv), "--nperseg", str(NPERSEG), "--overlap",
               "0.5", "-o", str(work / "spectral.csv")]
    script = work / "numpy_version.py"
    script.write_text(WHOLE_PROCESS)
    spectral_e2e, numpy_e2e, numpy_process = median_times([
        lambda: subprocess.run(command, check=True, stdout=subprocess.DEVNULL),
        lambda: numpy_end_to_end(csv),
        lambda: subprocess.run([sys.executable, str(script), str(csv), str(work / "numpy.csv")],
                               check=True),
    ], runs)

    rows = [
        ("kernel", "spectral, 2 threads", kernel["2"], None),
        ("kernel", "spectral, 1 thread", kernel["1"], kernel["1"] / kernel["2"]),
        ("kernel", "numpy (einsum, vectorised recursion)", numpy_kernel, numpy_kernel / kernel["2"]),
        ("kernel", "scipy.signal.csd per pair", scipy_kernel, scipy_kernel / kernel["2"]),
        ("end to end", "spectral coherence (process)", spectral_e2e, None),
        ("end to end", "numpy + pandas.read_csv (in process)", numpy_e2e, numpy_e2e / spectral_e2e),
        ("end to end", "numpy version (python3 process)", numpy_process,
         numpy_process / spectral_e2e),
    ]
    print(f"workload: {args.rows} rows x (time + {len(INPUTS)} inputs + 1 output), "
          f"{size_mb:.1f} MB CSV, fs {FS:g} Hz, nperseg {NPERSEG}, noverlap {NOVERLAP}; "
          f"median of {runs} runs")
    print()
    print("| stage | implementation | median time | spectral is faster by |")
    print("|---|---|---:|---:|")
    for stage, name, seconds, ratio in rows:
        ratio_text = "" if ratio is None else f"{ratio:.1f}x"
        if name == "spectral, 1 thread":
            ratio_text = f"(2 threads / 1 thread: {ratio:.2f}x)"
        print(f"| {stage} | {name} | {seconds * 1e3:.1f} ms | {ratio_text} |")
    print()
    print(f"kernel in {paired['pairs']} alternating pairs (examples/thread_ratio.rs): "
          f"1 thread {paired['one_thread_s'] * 1e3:.1f} ms, {paired['threads']} threads "
          f"{paired['all_threads_s'] * 1e3:.1f} ms, median of the per-pair ratios "
          f"{paired['paired_ratio']:.2f}x")
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo")
                if l.startswith("model name")), "unknown")
    print(f"machine: {os.cpu_count()} CPUs (nproc {os.cpu_count()}), {cpu}; "
          f"numpy {np.__version__}, scipy {scipy.__version__}, pandas {pd.__version__}")
    print("command: python3 benches/compare/compare.py " + " ".join(sys.argv[1:]))


if __name__ == "__main__":
    main()
