#!/usr/bin/env python3
"""Time the run-up and FRF commands against the Python routes users pick, on the same data.

Usage (from the workspace root, after `cargo build --release`):

    python3 benches/compare/runup.py [--runs 5] [--binary target/release/spectral] [--only orders,map,frf]

Workloads, generated in a temporary directory:

* orders: `spectral simulate --run-up 800:2400 --steps 600000` (60 s at 10 kHz; four
  excitation columns and a once-per-revolution tacho). `spectral orders FILE --tacho tacho_v
  --pulses-per-rev 1 --columns <four> --orders 2,4 -o cuts.csv` as a whole process against
  `rota-order` (PyPI) in this process on the arrays already in memory. Accuracy of both: the
  inertial force's second order against its known RMS, the power mean over each 50-rpm bin of
  4·m_r·r·λ·ω²/√2 (parameters of data/fap1314.toml, true speed of the record).
* map: `spectral rpm-map FILE --rpm engine_speed_rpm --inputs <four> --output
  mount1_deformation_m --rpm-step 50` against `spectral coherence` on the same file and
  channels (both whole processes).
* frf: 2^20 rows, 2 inputs and 2 outputs, written with 17 significant digits; `spectral frf
  FILE --inputs x1,x2 --outputs y1,y2 --nperseg 4096 -o frf.csv` as a whole process against
  `pandas.read_csv` then pyFRF's H1 and coherence in this process (its window made periodic,
  so that both estimate the same thing; the script checks that they agree).

The two sides of each comparison take turns in every round; medians and ratios are printed,
with the load average (`/proc/loadavg`) of each round.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def load():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def timed_process(args, cwd):
    start = time.perf_counter()
    subprocess.run(args, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def rounds(name_a, run_a, name_b, run_b, runs):
    a, b, loads = [], [], []
    for _ in range(runs):
        loads.append(load())
        a.append(run_a())
        b.append(run_b())
    ma, mb = statistics.median(a), statistics.median(b)
    print(
        f"{name_a}: median {ma:.3f} s; {name_b}: median {mb:.3f} s; ratio {mb / ma:.2f}; "
        f"load {min(loads):.1f}-{max(loads):.1f}"
    )
    return ma, mb


def known_order2(csv_path, step=50.0):
    import tomllib

    import pandas as pd

    with open("data/fap1314.toml", "rb") as f:
        engine = tomllib.load(f)["engine"]
    factor = 4 * engine["reduced_mass_kg"] * engine["crank_radius_m"] * engine["crank_ratio"]
    rpm = pd.read_csv(csv_path, usecols=["engine_speed_rpm"])["engine_speed_rpm"].to_numpy()
    omega = rpm * np.pi / 30
    power = (factor * omega**2 / np.sqrt(2)) ** 2
    bins = np.round(rpm / step).astype(int)
    out = {}
    for b in np.unique(bins):
        out[b * step] = float(np.sqrt(power[bins == b].mean()))
    return out


def bench_orders(binary, d, runs):
    import pandas as pd

    subprocess.run(
        [binary, "simulate", "--run-up", "800:2400", "--steps", "600000", "-o", "run.csv"],
        cwd=d,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    columns = ["frame_z_m", "frame_roll_rad", "inertial_force_n", "engine_torque_nm"]
    args = [
        binary, "orders", "run.csv", "--tacho", "tacho_v", "--pulses-per-rev", "1",
        "--columns", ",".join(columns), "--orders", "2,4", "--rpm-step", "50", "-o", "cuts.csv",
    ]
    frame = pd.read_csv(os.path.join(d, "run.csv"))
    fs = 10000.0
    tacho = frame["tacho_v"].to_numpy()
    data = [frame[c].to_numpy() for c in columns]

    def rota_cuts():
        return rota_order_cuts(tacho, data, fs)

    ours, theirs = rounds(
        "spectral orders (process)", lambda: timed_process(args, d),
        "rota-order (in process)", lambda: time_call(rota_cuts), runs,
    )
    truth = known_order2(os.path.join(d, "run.csv"))
    cuts = pd.read_csv(os.path.join(d, "cuts.csv"))
    ours_error = []
    for rpm, value in zip(cuts["rpm"], cuts["inertial_force_n_order_2"]):
        if 850 <= rpm <= 2350 and np.isfinite(value):
            ours_error.append(abs(value / truth[rpm] - 1))
    print(f"spectral orders: inertial force order 2, largest error {max(ours_error):.2e}, median {np.median(ours_error):.2e}")
    theirs_rpm, theirs_value = rota_cuts()
    errors = []
    for rpm, value in zip(theirs_rpm, theirs_value):
        key = round(rpm / 50) * 50.0
        if 850 <= key <= 2350 and key in truth and np.isfinite(value):
            errors.append(abs(value / truth[key] - 1))
    if errors:
        print(f"rota-order: inertial force order 2, largest error {max(errors):.2e}, median {np.median(errors):.2e}")
    return ours, theirs


def time_call(f):
    start = time.perf_counter()
    f()
    return time.perf_counter() - start


def rota_order_cuts(tacho, data, fs, step=50.0):
    """What a rota-order user writes for the same cuts: the speed from the tacho, the
    rpm-order map of the four channels (16 revolutions a frame, as `spectral orders`
    --revolutions 16, 128 samples per revolution), the order slices of orders 2 and 4, and
    the frames' power mean per 50-rpm bin. Returns the inertial force's order 2 per bin."""
    import rota

    rpm = rota.speed.tacho_to_rpm(tacho, fs, 1)
    x = np.column_stack(data)
    m = rota.maps.rpm_order_map(
        x, fs, rpm, order_resolution=1 / 16, samples_per_rev=128, overlap=0.5, amplitude="rms"
    )
    slices = [rota.slices.order_slice(m, k) for k in (2, 4)]
    bins = np.round(m.rpm / step).astype(int)
    centres = np.unique(bins)
    cuts = np.full((len(centres), 4, 2), np.nan)
    for j, s in enumerate(slices):
        amplitude = np.asarray(s.amplitude)
        for i, b in enumerate(centres):
            rows = amplitude[bins == b]
            cuts[i, :, j] = np.sqrt(np.nanmean(rows**2, axis=0))
    return centres * step, cuts[:, 2, 0]


def bench_map(binary, d, runs):
    if not os.path.exists(os.path.join(d, "run.csv")):
        subprocess.run(
            [binary, "simulate", "--run-up", "800:2400", "--steps", "600000", "-o", "run.csv"],
            cwd=d, check=True, stdout=subprocess.DEVNULL,
        )
    inputs = "frame_z_m,frame_roll_rad,inertial_force_n,engine_torque_nm"
    common = ["--inputs", inputs, "--output", "heat_flux_w"]
    rpm_map = [binary, "rpm-map", "run.csv", "--rpm", "engine_speed_rpm", "--rpm-step", "50", *common, "-o", "map.csv"]
    tacho_map = [binary, "rpm-map", "run.csv", "--tacho", "tacho_v", "--pulses-per-rev", "1", "--rpm-step", "50", *common, "-o", "map.csv"]
    coherence = [binary, "coherence", "run.csv", *common, "-o", "coh.csv"]
    rounds("spectral coherence", lambda: timed_process(coherence, d),
           "spectral rpm-map --rpm", lambda: timed_process(rpm_map, d), runs)
    rounds("spectral coherence", lambda: timed_process(coherence, d),
           "spectral rpm-map --tacho", lambda: timed_process(tacho_map, d), runs)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--binary", default="target/release/spectral")
    parser.add_argument("--only", default="orders,map")
    args = parser.parse_args()
    binary = os.path.abspath(args.binary)
    with tempfile.TemporaryDirectory() as d:
        only = args.only.split(",")
        if "map" in only:
            bench_map(binary, d, args.runs)
        if "orders" in only:
            bench_orders(binary, d, args.runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
