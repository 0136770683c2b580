#!/usr/bin/env python3
"""Reference spectra for tests/spectra.rs (run from the repository root).

Reads tests/data/miso_small.csv and writes, with scipy.signal.welch / scipy.signal.csd, the
columns of `spectral spectra` for two settings:

spectra_small_scipy_default.csv  nperseg 256, periodic Hann, 50 % overlap, constant detrend,
                                 density scaling (the defaults)
spectra_small_scipy_options.csv  hamming, nperseg 200, noverlap 50, nfft 256, linear detrend,
                                 spectrum scaling

The first line of each file records the scipy and numpy versions.
"""
import numpy as np
import scipy
from scipy import signal

data = np.genfromtxt("tests/data/miso_small.csv", delimiter=",", names=True)
names = ["engine_n", "road_m", "response_m"]
fs = 1.0 / (data["time_s"][1] - data["time_s"][0])
settings = {
    "default": dict(fs=fs, nperseg=256),
    "options": dict(fs=fs, window="hamming", nperseg=200, noverlap=50, nfft=256,
                    detrend="linear", scaling="spectrum"),
}
for label, kw in settings.items():
    columns = {}
    for name in names:
        f, p = signal.welch(data[name], **kw)
        columns["frequency_hz"] = f
        columns[f"psd_{name}"] = p
    for i, x in enumerate(names):
        for y in names[i + 1:]:
            _, c = signal.csd(data[x], data[y], **kw)
            columns[f"csd_{x}_{y}_re"] = c.real
            columns[f"csd_{x}_{y}_im"] = c.imag
    order = ["frequency_hz"] + [f"psd_{n}" for n in names] + [
        k for k in columns if k.startswith("csd_")]
    with open(f"tests/data/spectra_small_scipy_{label}.csv", "w") as fh:
        fh.write(f"# scipy {scipy.__version__}, numpy {np.__version__}: {kw}\n")
        fh.write(",".join(order) + "\n")
        for row in zip(*(columns[k] for k in order)):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
