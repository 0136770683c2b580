#!/usr/bin/env python3
"""MATLAB fixtures whose sampling rate comes from well-known metadata (run from the repo root).

Writes into tests/data/rig/mat/ (the first 1024 samples of engine_n and response_m of
common.py, at 1000 Hz):
- rate_sample_rate.mat: scipy.io.savemat (level 5) of a scalar `sample_rate` = 1000.0 and
  the two channels (no `fs`).
- rate_time_vector.mat: scipy.io.savemat of a time vector `t` = arange(n) / 1000 (n×1) and
  the two channels: the rate is 1000 Hz and `t` is no channel.
- rate_v73_locale.mat: h5py (MAT v7.3) with a scalar `SampleRate` = 1000.0, the two
  channels, and a header text written in Windows-1252 ("Erstellt am: Mär 5 ... Prüfstand"),
  not UTF-8: shown lossily, without mojibake.
Twin: rate.csv (time_s, engine_n, response_m).
"""
import pathlib
import struct
import sys

import h5py
import numpy as np
import scipy
import scipy.io

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from common import FS, signals, write_csv  # noqa: E402

OUT = pathlib.Path(__file__).parent / "mat"
N = 1024


def main():
    _, x = signals()
    engine = x[:N, 0].copy()
    response = x[:N, 4].copy()
    write_csv(OUT / "rate.csv", ["engine_n", "response_m"], [engine, response])
    scipy.io.savemat(OUT / "rate_sample_rate.mat",
                     {"sample_rate": FS, "engine_n": engine[:, None], "response_m": response[:, None]})
    scipy.io.savemat(OUT / "rate_time_vector.mat",
                     {"t": (np.arange(N) / FS)[:, None], "engine_n": engine[:, None],
                      "response_m": response[:, None]})
    path = OUT / "rate_v73_locale.mat"
    with h5py.File(path, "w", userblock_size=512, libver="earliest") as f:
        for name, value in [("SampleRate", np.array([[FS]])), ("engine_n", engine[None, :]),
                            ("response_m", response[None, :])]:
            ds = f.create_dataset(name, data=value)
            ds.attrs.create("MATLAB_class", np.bytes_("double"))
    text = "MATLAB 7.3 MAT-file, Platform: PCWIN64, Erstellt am: Mär 5 10:00:00 2026 Prüfstand".encode("cp1252")
    head = text.ljust(116, b" ") + b"\0" * 8 + struct.pack("<H", 0x0200) + b"IM"
    with open(path, "r+b") as fh:
        fh.write(head.ljust(512, b"\0"))
    source = OUT / "SOURCE.txt"
    lines = [line for line in source.read_text().splitlines() if not line.startswith("rate")]
    lines.append(f"rate_*.mat, rate.csv: tests/data/rig/generate_mat_rates.py with scipy "
                 f"{scipy.__version__}, h5py {h5py.__version__} (numpy {np.__version__}).")
    source.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
