#!/usr/bin/env python3
"""Time `spectral coherence` against the two usual Python routes, on the same data, in one run.

Usage (from the workspace root):

    python3 benches/compare/compare.py [--runs 7] [--rows 524288] [--keep DIR]
    python3 benches/compare/compare.py --sweep [2,4,8,16,32,64] [--runs 3] [--binary PATH]
    python3 benches/compare/compare.py --digits [--runs 7] [--binary PATH]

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

With --sweep, it times instead how both scale with the number of channels p (2, 4, ..., 64 by
default): for each p, a raw f64 file of 262144 samples x p channels (p - 1 correlated inputs
and an output driven by them), and, taking turns in each round,

* `spectral coherence FILE --format f64 --channels p --fs 10000 --nperseg 4096` as a process
  (wall time: start, read, Welch, conditioning, statistics, summary),
* the numpy pipeline in this process: the file read with numpy.fromfile, one rfft over all
  segments and channels, the matrices F^H F of every bin by one batched matmul, and the
  ordered conditioning of every bin by one batched numpy.linalg.cholesky,

and prints a markdown table of the medians (at least 3 rounds). Before timing, spectral's
multiple coherence (`-o`) is checked against numpy's for each p.

With --digits, it writes the reference samples twice, at 12 significant digits and as
pandas' `to_csv()` writes arbitrary doubles (shortest round trip: mostly 16 and 17 digits),
and times `spectral coherence` on each as a process against pandas.read_csv + numpy in
process, the four taking turns in each round.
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


def signals(rows, seed=1314):
    """Four correlated inputs and an output driven by all four plus noise: (rows, 5)."""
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
    return np.column_stack([x1, x2, x3, x4, y])


def generate(path, rows, seed=1314):
    """The workload of `signals` as CSV with a time column, 9 significant digits."""
    x = signals(rows, seed)
    frame = pd.DataFrame({"time_s": np.arange(rows) / FS})
    for name, column in zip(INPUTS + [OUTPUT], x.T):
        frame[name] = column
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


# --- the channel sweep --------------------------------------------------------------------

SWEEP_CHANNELS = (2, 4, 8, 16, 32, 64)
SWEEP_SAMPLES = 262144
SWEEP_NPERSEG = 4096


def generate_raw(path, channels, samples=SWEEP_SAMPLES, seed=1314):
    """Raw little-endian f64, channels interleaved: channels - 1 inputs, mixed so that they
    are correlated, and a last channel driven by all of them plus noise."""
    rng = np.random.default_rng(seed + channels)
    q = channels - 1
    white = rng.standard_normal((channels, samples))
    mixing = np.eye(q) + 0.3 * rng.standard_normal((q, q)) / np.sqrt(q)
    inputs = mixing @ white[:q]
    inputs[0] = scipy.signal.lfilter([1.0], [1.0, -0.9], inputs[0])
    gains = rng.uniform(0.2, 1.0, q)
    output = gains @ inputs + 0.5 * white[q]
    frames = np.vstack([inputs, output[None, :]]).T  # (samples, channels)
    np.ascontiguousarray(frames, dtype="<f8").tofile(path)


def numpy_batched(path, channels, fs=FS, nperseg=SWEEP_NPERSEG):
    """The numpy pipeline: read, frame, one rfft, G = F^H F by batched matmul, and ordered
    conditioning by batched Cholesky. Inputs 0 .. p-2 in order, output p-1."""
    x = np.fromfile(path, dtype="<f8").reshape(-1, channels).T  # (channels, samples)
    noverlap = nperseg // 2
    step = nperseg - noverlap
    window = scipy.signal.get_window("hann", nperseg)
    segments = (x.shape[1] - noverlap) // step
    frames = np.lib.stride_tricks.sliding_window_view(x, nperseg, axis=1)[:, ::step][:, :segments]
    frames = (frames - frames.mean(axis=-1, keepdims=True)) * window
    spectra = np.fft.rfft(frames, axis=-1)  # (channels, segments, bins)
    # Contiguous per bin, so that matmul hands each bin's product to BLAS.
    f = np.ascontiguousarray(spectra.transpose(2, 1, 0))  # (bins, segments, channels)
    g = f.conj().transpose(0, 2, 1) @ f  # G[k, i, j] = sum_s conj(X_i) X_j
    scale = np.full(g.shape[0], 2.0 / (fs * (window**2).sum() * segments))
    scale[0] /= 2
    if nperseg % 2 == 0:
        scale[-1] /= 2
    g *= scale[:, None, None]
    # Ordered conditioning: with G = L L^H, |L[q, r]|^2 is the output spectrum coherent with
    # input r conditioned on the inputs before it, and the sum of |L[q, m]|^2 for m >= r the
    # output spectrum conditioned on the inputs before r.
    q = channels - 1
    lower = np.linalg.cholesky(g)
    row = np.abs(lower[:, q, :]) ** 2  # (bins, channels)
    remaining = np.cumsum(row[:, ::-1], axis=1)[:, ::-1]
    gyy = g[:, q, q].real
    diagonal = np.einsum("kii->ki", g).real
    ordinary = np.abs(g[:, :q, q]) ** 2 / (diagonal[:, :q] * gyy[:, None])
    partial = row[:, :q] / remaining[:, :q]
    multiple = 1.0 - row[:, q] / gyy
    return ordinary, partial, multiple


def release_binary(root):
    """Build the release binary and return its path (CARGO_TARGET_DIR or target/)."""
    subprocess.check_call(["cargo", "build", "--release", "--quiet"], cwd=root)
    target = Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    if not target.is_absolute():
        target = root / target
    return target / "release" / "spectral"


def sweep(channel_counts, runs, binary, work):
    rows = []
    for channels in channel_counts:
        path = work / f"sweep_{channels}.f64"
        if not path.exists():
            generate_raw(path, channels)
        command = [str(binary), "coherence", str(path), "--format", "f64", "--channels",
                   str(channels), "--fs", f"{FS:g}", "--nperseg", str(SWEEP_NPERSEG)]
        # The two agree before they are timed.
        checked = work / f"sweep_{channels}.csv"
        subprocess.run(command + ["-o", str(checked)], check=True, stdout=subprocess.DEVNULL)
        _, _, multiple = numpy_batched(path, channels)
        theirs = pd.read_csv(checked)["multiple"].to_numpy()
        assert np.allclose(theirs, multiple, rtol=1e-6, atol=1e-9), channels
        spectral_s, numpy_s = median_times([
            lambda: subprocess.run(command, check=True, stdout=subprocess.DEVNULL),
            lambda: numpy_batched(path, channels),
        ], runs)
        rows.append((channels, spectral_s, numpy_s))
        print(f"p = {channels}: spectral {spectral_s:.3f} s, numpy {numpy_s:.3f} s",
              file=sys.stderr, flush=True)
    print(f"workload: {SWEEP_SAMPLES} samples x p channels, raw f64, fs {FS:g} Hz, nperseg "
          f"{SWEEP_NPERSEG}, 50 % overlap, inputs 1 .. p-1 and the output p; median of {runs} "
          f"rounds, the two taking turns")
    print()
    print("| p | spectral s | numpy s | ratio |")
    print("|---:|---:|---:|---:|")
    for channels, spectral_s, numpy_s in rows:
        print(f"| {channels} | {spectral_s:.3f} | {numpy_s:.3f} | {numpy_s / spectral_s:.2f} |")
    print()
    print("spectral s: `spectral coherence FILE --format f64 --channels p --fs 10000 --nperseg "
          "4096` as a process; numpy s: numpy.fromfile, one rfft, batched matmul F^H F, batched "
          "numpy.linalg.cholesky, in this process; ratio: numpy s / spectral s")


# --- the same samples at 12 and at 17 significant digits -----------------------------------

DIGIT_FORMATS = (
    ("%.12g", "12 digits (float_format='%.12g')"),
    (None, "17 digits (pandas' default: shortest round trip, as repr)"),
)


def digits(runs, binary, work, rows):
    """`spectral coherence` on the same samples written at 12 and at full precision (as
    `DataFrame.to_csv()` writes arbitrary doubles), each against pandas.read_csv + numpy in
    this process; the four runs take turns within each round."""
    x = signals(rows)
    cases = []
    for float_format, label in DIGIT_FORMATS:
        path = work / ("digits_12.csv" if float_format else "digits_17.csv")
        if not path.exists():
            frame = pd.DataFrame({"time_s": np.arange(rows) / FS})
            for name, column in zip(INPUTS + [OUTPUT], x.T):
                frame[name] = column
            frame.to_csv(path, index=False, float_format=float_format)
        command = [str(binary), "coherence", str(path), "--nperseg", str(NPERSEG),
                   "--overlap", "0.5", "-o", str(work / "digits_out.csv")]
        cases.append((label, path, command))
    functions = []
    for _, path, command in cases:
        functions.append(lambda c=command: subprocess.run(c, check=True, stdout=subprocess.DEVNULL))
        functions.append(lambda p=path: numpy_end_to_end(p))
    times = median_times(functions, runs)
    print(f"workload: {rows} rows x (time + {len(INPUTS)} inputs + 1 output), fs {FS:g} Hz, "
          f"nperseg {NPERSEG}, 50 % overlap; median of {runs} rounds, the four taking turns")
    print()
    print("| file | MB | spectral coherence (process) | pandas.read_csv + numpy (in process) | ratio |")
    print("|---|---:|---:|---:|---:|")
    for (label, path, _), ours, theirs in zip(cases, times[0::2], times[1::2]):
        print(f"| {label} | {path.stat().st_size / 1e6:.1f} | {ours * 1e3:.1f} ms | "
              f"{theirs * 1e3:.1f} ms | {theirs / ours:.2f}x |")


def channel_list(text):
    counts = [int(v) for v in text.split(",") if v.strip()]
    if not counts or any(c < 2 for c in counts):
        raise argparse.ArgumentTypeError("channel counts must be 2 or more")
    return counts


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--rows", type=int, default=524288)
    parser.add_argument("--keep", type=Path, help="keep the workload in this directory")
    parser.add_argument("--sweep", type=channel_list, nargs="?",
                        const=list(SWEEP_CHANNELS), metavar="P,P,...",
                        help="time spectral and numpy by channel count instead "
                             "(default counts: 2,4,8,16,32,64)")
    parser.add_argument("--digits", action="store_true",
                        help="time instead the end-to-end run on the same samples at 12 "
                             "and at 17 significant digits")
    parser.add_argument("--binary", type=Path,
                        help="the spectral binary for --sweep and --digits (default: build "
                             "the release one)")
    args = parser.parse_args()
    runs = max(args.runs, 5)
    root = Path(__file__).resolve().parents[2]
    work = Path(args.keep or tempfile.mkdtemp(prefix="miso-compare-"))
    work.mkdir(parents=True, exist_ok=True)
    if args.digits:
        binary = args.binary or release_binary(root)
        digits(runs, binary, work, args.rows)
        print("command: python3 benches/compare/compare.py " + " ".join(sys.argv[1:]))
        return
    if args.sweep:
        binary = args.binary or release_binary(root)
        sweep(args.sweep, max(args.runs, 3), binary, work)
        print("command: python3 benches/compare/compare.py " + " ".join(sys.argv[1:]))
        return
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
