#!/usr/bin/env python3
"""The speed and memory targets of the arithmetic core, measured in one run.

Usage (from the workspace root; needs numpy, scipy, pandas, nptdms, threadpoolctl; numpy's
OpenBLAS choosing its own kernel, as on a user's machine):

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \\
        python3 benches/compare/targets.py [--runs 5] [--binary target/release/spectral] [--keep DIR]

Cases, each printed with the load average (1 min) before and after it; the two sides of a
comparison take turns within each round, medians of RUNS rounds:

* raw f64, 262144 samples, nperseg 4096, p = 16 and 64: `spectral coherence FILE --format f64
  --channels p --fs 10000 --nperseg 4096` as a whole process against numpy in process
  (numpy.fromfile, one rfft, batched matmul F^H F, batched Cholesky: compare.numpy_batched);
* `spectral bench --channels 64 --sizes 4096`: products, peak and products / peak;
* TDMS 5 x 524288 (nptdms's writer), nperseg 8192: the whole process against
  nptdms.TdmsFile.read + the numpy pipeline of compare.py in process;
* CSV 5 x 524288 (plus time), nperseg 8192, written by pandas at 12 digits and with its
  default shortest round trip (16-17 digits): the whole process against pandas.read_csv +
  the numpy pipeline in process;
* peak RSS (`/usr/bin/time -f %M`) of `spectral coherence` at p = 128 (524288 samples,
  nperseg 4096) and p = 256 (262144 samples, nperseg 1024).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import compare  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def load():
    return os.getloadavg()[0]


def blas():
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "threadpoolctl not installed"
    return "; ".join(
        f"{i.get('internal_api')} {i.get('version')} kernel {i.get('architecture')} "
        f"threads {i.get('num_threads')}"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    )


def interleaved(functions, runs):
    """Median seconds of each function, the functions taking turns in each round, after one
    warm-up round."""
    for f in functions:
        f()
    return compare.median_times(functions, runs)


def run(command):
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


def raw_cases(binary, work, runs):
    for channels in (16, 64):
        path = work / f"raw_{channels}.f64"
        if not path.exists():
            compare.generate_raw(path, channels)
        command = [str(binary), "coherence", str(path), "--format", "f64", "--channels",
                   str(channels), "--fs", "10000", "--nperseg", "4096"]
        before = load()
        ours, theirs = interleaved([lambda: run(command),
                                    lambda: compare.numpy_batched(path, channels)], runs)
        print(f"| raw f64 262144 x {channels}, nperseg 4096 | {ours:.3f} s | {theirs:.3f} s | "
              f"{theirs / ours:.2f}x | {before:.1f} / {load():.1f} |", flush=True)


def tdms_case(binary, work, runs):
    from nptdms import ChannelObject, TdmsFile, TdmsWriter

    names = compare.INPUTS + [compare.OUTPUT]
    path = work / "rig.tdms"
    if not path.exists():
        rng = np.random.default_rng(1314)
        x = rng.standard_normal((len(names), 524288))
        x[-1] += 0.5 * x[:-1].sum(axis=0)
        props = {"wf_increment": 1.0 / compare.FS, "wf_start_offset": 0.0}
        with TdmsWriter(str(path)) as writer:
            writer.write_segment([ChannelObject("rig", n, x[i], properties=props)
                                  for i, n in enumerate(names)])
    command = [str(binary), "coherence", str(path), "--nperseg", "8192",
               "-o", str(work / "tdms_out.csv")]

    def theirs():
        tdms = TdmsFile.read(str(path))
        data = np.vstack([tdms["rig"][n][:] for n in names])
        compare.condition(compare.numpy_matrix(data))

    before = load()
    ours, numpy_s = interleaved([lambda: run(command), theirs], runs)
    print(f"| TDMS 5 x 524288, nperseg 8192 | {ours:.3f} s | {numpy_s:.3f} s | "
          f"{numpy_s / ours:.2f}x | {before:.1f} / {load():.1f} |", flush=True)


def csv_cases(binary, work, runs):
    rows = 524288
    x = compare.signals(rows)
    for float_format, label in [("%.12g", "12 digits"), (None, "17 digits (pandas default)")]:
        path = work / ("csv_12.csv" if float_format else "csv_17.csv")
        if not path.exists():
            frame = pd.DataFrame({"time_s": np.arange(rows) / compare.FS})
            for name, column in zip(compare.INPUTS + [compare.OUTPUT], x.T):
                frame[name] = column
            frame.to_csv(path, index=False, float_format=float_format)
        command = [str(binary), "coherence", str(path), "--nperseg", "8192", "--overlap", "0.5",
                   "-o", str(work / "csv_out.csv")]
        before = load()
        ours, theirs = interleaved([lambda: run(command),
                                    lambda: compare.numpy_end_to_end(path)], runs)
        print(f"| CSV 5 x 524288, {label}, nperseg 8192 | {ours:.3f} s | {theirs:.3f} s | "
              f"{theirs / ours:.2f}x | {before:.1f} / {load():.1f} |", flush=True)


def bench_case(binary):
    before = load()
    out = subprocess.run([str(binary), "bench", "--channels", "64", "--sizes", "4096", "--json"],
                         check=True, capture_output=True, text=True).stdout
    measures = {m["measure"]: m["median"] for m in json.loads(out)["measures"]}
    print(f"\n`spectral bench --channels 64 --sizes 4096` (load {before:.1f} / {load():.1f}): "
          + ", ".join(f"{k} {measures[k]:.3g}" for k in
                      ("products_rate", "peak", "products/peak", "conditioning",
                       "conditioning_rate", "conditioning/peak") if k in measures), flush=True)


def rss_cases(binary, work):
    for channels, samples, nperseg in ((128, 524288, 4096), (256, 262144, 1024)):
        path = work / f"rss_{channels}.f64"
        if not path.exists():
            rng = np.random.default_rng(channels)
            # Written in blocks of rows, so that this process stays small too.
            with open(path, "wb") as fh:
                for start in range(0, samples, 65536):
                    n = min(65536, samples - start)
                    fh.write(rng.standard_normal((n, channels)).astype("<f8").tobytes())
        before = load()
        result = subprocess.run(
            ["/usr/bin/time", "-f", "%M %e", str(binary), "coherence", str(path), "--format",
             "f64", "--channels", str(channels), "--fs", "10000", "--nperseg", str(nperseg),
             "-o", str(work / "rss_out.csv")],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        kb, seconds = result.stderr.strip().splitlines()[-1].split()
        print(f"peak RSS p = {channels}, {samples} samples, nperseg {nperseg}: "
              f"{int(kb) / 1024:.0f} MiB ({seconds} s; load {before:.1f} / {load():.1f})",
              flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--binary", type=Path, default=Path("target/release/spectral"))
    parser.add_argument("--keep", type=Path, help="keep the workloads in this directory")
    parser.add_argument("--only", default="raw,bench,tdms,csv,rss",
                        help="comma-separated cases to run")
    args = parser.parse_args()
    only = set(args.only.split(","))
    print(f"numpy {np.__version__}; BLAS: {blas()}; OPENBLAS_CORETYPE "
          f"{os.environ.get('OPENBLAS_CORETYPE', 'unset')}")
    with tempfile.TemporaryDirectory() as scratch:
        work = args.keep or Path(scratch)
        work.mkdir(parents=True, exist_ok=True)
        print(f"\nmedians of {args.runs} rounds, taking turns\n")
        print("| case | spectral (whole process) | numpy side (in process) | ratio | load before / after |")
        print("|---|---:|---:|---:|---:|")
        if "raw" in only:
            raw_cases(args.binary, work, args.runs)
        if "tdms" in only:
            tdms_case(args.binary, work, args.runs)
        if "csv" in only:
            csv_cases(args.binary, work, args.runs)
        if "bench" in only:
            bench_case(args.binary)
        if "rss" in only:
            rss_cases(args.binary, work)


if __name__ == "__main__":
    main()
