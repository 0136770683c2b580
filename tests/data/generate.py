#!/usr/bin/env python3
"""Make the small end-to-end fixtures in tests/data (run from the repository root).

miso_small.csv: time_s, two correlated inputs and an output, 3000 rows at 500 Hz.
miso_small_scipy.csv: scipy.signal.welch / coherence of that file with nperseg 256 (Hann,
50 % overlap, constant detrend), the reference for tests/coherence.rs.
"""
import numpy as np
import scipy
from scipy import signal

rng = np.random.default_rng(7)
n, fs = 3000, 500.0
t = np.arange(n) / fs
engine = rng.standard_normal(n)
road = 0.6 * engine + rng.standard_normal(n)
response = signal.lfilter([0.5, 0.3], [1.0, -0.4], engine) + 0.8 * road + 0.3 * rng.standard_normal(n)
with open("tests/data/miso_small.csv", "w") as fh:
    fh.write("time_s,engine_n,road_m,response_m\n")
    for row in zip(t, engine, road, response):
        fh.write(",".join(repr(float(v)) for v in row) + "\n")

kw = dict(fs=fs, nperseg=256)
f, pyy = signal.welch(response, **kw)
_, c_engine = signal.coherence(engine, response, **kw)
_, c_road = signal.coherence(road, response, **kw)
with open("tests/data/miso_small_scipy.csv", "w") as fh:
    fh.write(f"# scipy {scipy.__version__}, numpy {np.__version__}: welch/coherence, nperseg 256\n")
    fh.write("frequency_hz,output_psd,ordinary_engine_n,ordinary_road_m\n")
    for row in zip(f, pyy, c_engine, c_road):
        fh.write(",".join(repr(float(v)) for v in row) + "\n")
print("wrote tests/data/miso_small.csv and miso_small_scipy.csv, scipy", scipy.__version__)
