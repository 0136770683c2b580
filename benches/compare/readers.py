#!/usr/bin/env python3
"""Rig-format reading speed, and a TDMS recording end to end against nptdms + numpy.

Usage (from the workspace root; needs numpy, scipy, pandas, nptdms, asammdf, h5py):

    python3 benches/compare/readers.py [--rows 524288] [--runs 7] [--keep DIR]

1. Writes 5 channels × ROWS samples (f64, 10 kHz) with each format's own writer: TDMS
   (nptdms), MDF 4 uncompressed and transposed-deflate (asammdf, compression 0 and 2), MAT v5
   (scipy.io.savemat) and v7.3 (h5py), CSV, and times the reader alone on each
   (`cargo run --release --example read_speed`: MB/s of file size, median of 5).
2. Times `spectral coherence FILE.tdms --nperseg 8192 -o out.csv` as a whole process against
   `nptdms.TdmsFile.read` + the vectorised numpy pipeline of compare.py in this process,
   the two taking turns, medians of RUNS, and prints the ratio.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import compare  # noqa: E402

NAMES = compare.INPUTS + [compare.OUTPUT]


def signals(rows, seed=1314):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((len(NAMES), rows))
    x[-1] += 0.5 * x[:-1].sum(axis=0)
    return x


def write_all(directory, x):
    from nptdms import ChannelObject, TdmsWriter
    from asammdf import MDF, Signal
    import scipy.io
    import h5py

    files = {}
    path = directory / "rig.tdms"
    with TdmsWriter(str(path)) as writer:
        props = {"wf_increment": 1.0 / compare.FS, "wf_start_offset": 0.0}
        writer.write_segment([ChannelObject("rig", n, x[i], properties=props) for i, n in enumerate(NAMES)])
    files["tdms"] = path
    t = np.arange(x.shape[1]) / compare.FS
    for compression, label in [(0, "mdf4"), (2, "mdf4_transposed_deflate")]:
        mdf = MDF(version="4.10")
        mdf.append([Signal(x[i], t, name=n) for i, n in enumerate(NAMES)])
        path = directory / f"{label}.mf4"
        mdf.save(path, overwrite=True, compression=compression)
        files[label] = path
    path = directory / "rig_v5.mat"
    scipy.io.savemat(path, {n: x[i] for i, n in enumerate(NAMES)} | {"fs": compare.FS})
    files["mat_v5"] = path
    path = directory / "rig_v73.mat"
    with h5py.File(path, "w", userblock_size=512, libver="earliest") as h5:
        for i, n in enumerate(NAMES):
            h5.create_dataset(n, data=x[i][None, :]).attrs["MATLAB_class"] = np.bytes_("double")
        h5.create_dataset("fs", data=np.array([[compare.FS]])).attrs["MATLAB_class"] = np.bytes_("double")
    with open(path, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, written by readers.py".ljust(116) + b"\x00" * 8 + b"\x00\x02IM")
    files["mat_v73"] = path
    path = directory / "rig.csv"
    with open(path, "w") as fh:
        fh.write(",".join(["time_s"] + NAMES) + "\n")
        np.savetxt(fh, np.column_stack([t, x.T]), delimiter=",", fmt="%.17g")
    files["csv"] = path
    return files


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=524288)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--keep", type=Path)
    args = parser.parse_args()
    root = Path(__file__).resolve().parents[2]
    subprocess.check_call(["cargo", "build", "--release", "--quiet", "--example", "read_speed"], cwd=root)
    subprocess.check_call(["cargo", "build", "--release", "--quiet"], cwd=root)
    binary = root / "target" / "release" / "spectral"
    with tempfile.TemporaryDirectory() as scratch:
        directory = args.keep or Path(scratch)
        directory.mkdir(parents=True, exist_ok=True)
        x = signals(args.rows)
        files = write_all(directory, x)
        print("| format | file MB | reader MB/s |\n|---|---:|---:|")
        out = subprocess.check_output(
            [str(root / "target" / "release" / "examples" / "read_speed"), *map(str, files.values())], text=True
        )
        for label, line in zip(files, out.strip().splitlines()[1:]):
            _, size, _, _, rate = line.split(",")
            print(f"| {label} | {int(size) / 1e6:.1f} | {rate} |")
        from nptdms import TdmsFile

        def ours():
            subprocess.check_call(
                [str(binary), "coherence", str(files["tdms"]), "--nperseg", str(compare.NPERSEG), "-o", str(directory / "out.csv")],
                stdout=subprocess.DEVNULL,
            )

        def theirs():
            tdms = TdmsFile.read(str(files["tdms"]))
            data = np.vstack([tdms["rig"][n][:] for n in NAMES])
            compare.condition(compare.numpy_matrix(data))

        times = {"spectral": [], "nptdms+numpy": []}
        for _ in range(args.runs):
            for label, function in [("spectral", ours), ("nptdms+numpy", theirs)]:
                start = time.perf_counter()
                function()
                times[label].append(time.perf_counter() - start)
        a, b = statistics.median(times["spectral"]), statistics.median(times["nptdms+numpy"])
        print(f"\nTDMS {args.rows} x 5, nperseg {compare.NPERSEG}, medians of {args.runs} (taking turns):")
        print(f"  spectral coherence (whole process) {a:.3f} s; nptdms.TdmsFile.read + numpy (in process) {b:.3f} s; ratio {b / a:.2f}x")


if __name__ == "__main__":
    main()
