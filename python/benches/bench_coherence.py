#!/usr/bin/env python3
"""Time `miso.coherence` against the vectorised numpy pipeline, and a Dask fleet against none.

Usage (from the repository root, with `miso` installed: `pip install ./python`):

    python python/benches/bench_coherence.py [--runs 7] [--rows 524288] [--files 16]

1. Kernel, data in memory: `miso.coherence` on a (rows, 5) float64 array (nperseg 8192,
   overlap 0.5; everything the CLI's table holds) against the numpy version of
   benches/compare/compare.py (stride-trick framing, one rfft, einsum matrix, vectorised
   recursion; ordinary, partial and multiple coherence only), given its preferred
   (channels, samples) layout. The two take turns within each round; medians.
2. Fleet: `miso.fleet.coherence` on `--files` raw f64 files of (rows, 5) samples written to a
   temporary directory, without a client and with a 2-worker `LocalCluster` (processes, one
   thread each, started before the timing). Turns within each round; medians.

Prints the medians, the ratio and the overhead.
"""

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benches" / "compare"))
import compare  # noqa: E402  (the numpy baseline)

import miso  # noqa: E402

NAMES = compare.INPUTS + [compare.OUTPUT]


def workload(rows, seed=1314):
    """The compare.py workload: four correlated inputs and an output driven by all of them."""
    return compare.signals(rows, seed)


def medians(functions, runs):
    """compare.median_times after one warm-up round of each function."""
    for function in functions:
        function()
    return compare.median_times(functions, runs)


def kernel(rows, runs):
    x = workload(rows)
    channels_first = np.ascontiguousarray(x.T)

    def with_miso():
        return miso.coherence(x, fs=compare.FS, nperseg=compare.NPERSEG, names=NAMES)

    def with_numpy():
        g = compare.numpy_matrix(channels_first)
        return compare.condition(g)

    ours = with_miso()
    ordinary, partial, multiple = with_numpy()
    assert np.allclose(ours.multiple[1:-1], multiple[1:-1], rtol=1e-6, atol=1e-9)
    t_miso, t_numpy = medians([with_miso, with_numpy], runs)
    print(f"kernel, ({rows}, 5) float64 in memory, nperseg {compare.NPERSEG}, overlap 0.5:")
    print(f"  miso.coherence   {1e3 * t_miso:9.1f} ms (median of {runs})")
    print(f"  numpy pipeline   {1e3 * t_numpy:9.1f} ms (median of {runs})")
    print(f"  numpy / miso     {t_numpy / t_miso:9.2f} x")


def fleet(rows, files, runs):
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as directory:
        paths = []
        for n in range(files):
            path = Path(directory) / f"run{n:02}.f64"
            workload(rows, seed=n).astype("<f8").tofile(path)
            paths.append(str(path))
        options = dict(
            format="f64", channels=5, fs=compare.FS, names=NAMES, nperseg=compare.NPERSEG,
        )
        with LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
            host="127.0.0.1",
        ) as cluster, Client(cluster) as client:
            local = miso.fleet.coherence(paths, **options)
            remote = miso.fleet.coherence(paths, client=client, **options)
            assert local.to_pandas().equals(remote.to_pandas())
            t_local, t_client = medians(
                [
                    lambda: miso.fleet.coherence(paths, **options),
                    lambda: miso.fleet.coherence(paths, client=client, **options),
                ],
                runs,
            )
    print(f"fleet, {files} raw f64 files of ({rows}, 5), nperseg {compare.NPERSEG}:")
    print(f"  no client                {1e3 * t_local:9.1f} ms (median of {runs})")
    print(f"  LocalCluster, 2 workers  {1e3 * t_client:9.1f} ms (median of {runs})")
    print(f"  overhead                 {100 * (t_client / t_local - 1):+9.1f} %")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--rows", type=int, default=524288)
    parser.add_argument("--files", type=int, default=16)
    parser.add_argument("--skip-fleet", action="store_true")
    args = parser.parse_args()
    if args.runs < 5:
        parser.error("--runs must be at least 5")
    kernel(args.rows, args.runs)
    if not args.skip_fleet:
        fleet(args.rows, args.files, args.runs)
    print("command: python python/benches/bench_coherence.py " + " ".join(sys.argv[1:]))


if __name__ == "__main__":
    main()
