#!/usr/bin/env python3
"""A linear system recorded at two rates, for the resampling test (tests/rig.rs).

two_rates_linear.mf4 (asammdf): channel group "fast" holds the force at 1000 Hz, group
"slow" the response at 500 Hz. The response is the force through a band-limited linear
system (8th-order Butterworth low-pass at 150 Hz, then a 3-tap FIR), sampled every second
force sample, so below 150 Hz it is a linear function of the force: after resampling both
to one rate their coherence must stay near 1 in that band.
"""
import pathlib

import datetime

import asammdf
import numpy as np
import scipy
from asammdf import MDF, Signal
from scipy import signal

here = pathlib.Path(__file__).parent / "resample"
here.mkdir(exist_ok=True)

rng = np.random.default_rng(23)
n, fs = 16384, 1000.0
force = rng.standard_normal(n)
sos = signal.butter(8, 150.0, fs=fs, output="sos")
response = np.convolve(signal.sosfilt(sos, force), [0.5, 0.3, 0.2])[:n]
t_fast = np.arange(n) / fs
t_slow = np.arange(0, n, 2) / fs

mdf = MDF(version="4.10")
mdf.header.start_time = datetime.datetime(2026, 1, 5, 10, 0, 0, tzinfo=datetime.timezone.utc)
mdf.append([Signal(force, t_fast, name="force_n", unit="N")], acq_name="fast", comment="1000 Hz")
mdf.append(
    [Signal(response[::2], t_slow, name="response_m", unit="m")],
    acq_name="slow",
    comment="500 Hz",
)
mdf.save(here / "two_rates_linear.mf4", overwrite=True)
(here / "SOURCE.txt").write_text(
    f"two_rates_linear.mf4: written by asammdf {asammdf.__version__} (numpy {np.__version__}, "
    f"scipy {scipy.__version__} filter design) from tests/data/rig/generate_resample.py\n"
)
print("wrote", here / "two_rates_linear.mf4")
