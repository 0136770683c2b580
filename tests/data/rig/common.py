"""Shared by the rig-fixture writers: the samples every fixture holds, and the CSV twin.

Each format's fixture holds the same channels, so `spectral coherence` on the rig file
and on its CSV twin (written here, shortest round-trip digits) must agree. Run the writers
from the repository root: `python tests/data/rig/generate.py`.
"""
import numpy as np

FS = 1000.0
N = 4096
NAMES = ["engine_n", "road_m", "roll_rad", "torque_nm", "response_m"]
UNITS = ["N", "m", "rad", "N m", "m"]


def signals(n=N, fs=FS, seed=11):
    """(time_s, samples of shape (n, 5)): four correlated inputs and a linear response."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    engine = rng.standard_normal(n)
    road = 0.5 * engine + rng.standard_normal(n)
    roll = 0.3 * road + rng.standard_normal(n)
    torque = np.sin(2 * np.pi * 37.0 * t) + 0.5 * rng.standard_normal(n)
    response = (
        0.8 * engine
        + np.convolve(road, [0.4, 0.3, 0.2], mode="same")
        + 0.5 * roll
        + 0.2 * torque
        + 0.3 * rng.standard_normal(n)
    )
    return t, np.column_stack([engine, road, roll, torque, response])


def write_csv(path, names, columns, fs=FS):
    """A CSV twin: time_s then the columns, each value in shortest round-trip form."""
    columns = [np.asarray(c, dtype=np.float64) for c in columns]
    n = len(columns[0])
    with open(path, "w") as fh:
        fh.write(",".join(["time_s"] + list(names)) + "\n")
        for k in range(n):
            row = [repr(float(k / fs))] + [repr(float(c[k])) for c in columns]
            fh.write(",".join(row) + "\n")
