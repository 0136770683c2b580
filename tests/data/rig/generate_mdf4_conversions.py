#!/usr/bin/env python3
"""Write tests/data/rig/mdf4/conversions.mf4 with asammdf (run from the repo root).

One channel group at 1000 Hz, 240 samples, channels with the ASAM MDF 4 table and text
conversions (CC types) a rig file carries:
- `x` (f64, no conversion): a plain channel beside them.
- `tabi_c` (i16, CC 4, value to value with interpolation): raw sweeping -1500..1500,
  beyond both ends of the table (the end values hold there).
- `tab_gear` (u8, CC 5, value to value without interpolation): raw 0..59, including the
  midpoints between keys (the lower key's value wins a tie).
- `rtab_f` (f64, CC 6, value range to value, float raw: lower <= x < upper), with values
  in gaps between ranges (the default).
- `rtab_i` (i16, CC 6, integer raw: lower <= x <= upper).
- `state` (u8, CC 7, value to text), `band` (f64, CC 8, value range to text) and `alg`
  (f64, CC 3, algebraic): not numeric tables, skipped by the reader with their reason.

Twin conversions.csv (time_s, x, tabi_c, tab_gear, rtab_f, rtab_i): the values asammdf's
`MDF.get(name).samples` gives, except `rtab_i`: asammdf 8.8 applies the float rule's
`searchsorted` off by one to integer raw values (raw 4 in [3, 6] gets the default), so the
twin's `rtab_i` is computed here by the standard's rule (lower <= x <= upper, the first
range that holds x, else the default) with numpy; the script checks that asammdf agrees
on the raw values that lie on a range's upper bound, where its rule and the standard's meet.
"""
import datetime
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import common  # noqa: E402

import asammdf  # noqa: E402
from asammdf import MDF, Signal  # noqa: E402

OUT = pathlib.Path(__file__).parent / "mdf4"
N = 240
FS = 1000.0

TABI = {"raw_0": -1000, "phys_0": -40.0, "raw_1": 0, "phys_1": 0.0, "raw_2": 250, "phys_2": 12.5,
        "raw_3": 1000, "phys_3": 150.0, "interpolation": True}
TAB = {"raw_0": 0, "phys_0": 1.0, "raw_1": 10, "phys_1": 2.0, "raw_2": 20, "phys_2": 3.0,
       "raw_3": 40, "phys_3": 5.0, "interpolation": False}
RTAB_F = {"lower_0": -1.0, "upper_0": -0.25, "phys_0": -10.0, "lower_1": -0.25, "upper_1": 0.5,
          "phys_1": 0.0, "lower_2": 0.75, "upper_2": 1.0, "phys_2": 10.0, "default": 99.0}
RTAB_I = {"lower_0": -100, "upper_0": -1, "phys_0": -1.0, "lower_1": 0, "upper_1": 9,
          "phys_1": 0.5, "lower_2": 20, "upper_2": 29, "phys_2": 2.5, "default": -7.0}
TABX = {"val_0": 0, "text_0": "park", "val_1": 1, "text_1": "drive", "val_2": 2,
        "text_2": "reverse", "default_addr": "unknown"}
RTABX = {"lower_0": 0.0, "upper_0": 0.5, "text_0": "low", "lower_1": 0.5, "upper_1": 1.0,
         "text_1": "high", "default": "off"}


def rtab_int_standard(raw, conv):
    nr = sum(1 for k in conv if k.startswith("phys_"))
    out = np.full(len(raw), conv["default"], dtype=np.float64)
    done = np.zeros(len(raw), dtype=bool)
    for i in range(nr):
        hit = (~done) & (raw >= conv[f"lower_{i}"]) & (raw <= conv[f"upper_{i}"])
        out[hit] = conv[f"phys_{i}"]
        done |= hit
    return out


def main():
    k = np.arange(N)
    t = k / FS
    rng = np.random.default_rng(5)
    x = rng.standard_normal(N)
    tabi_raw = np.round(np.linspace(-1500, 1500, N)).astype(np.int16)
    tab_raw = (k % 60).astype(np.uint8)
    rtab_f_raw = np.round(np.linspace(-1.5, 1.5, N) * 16) / 16
    rtab_i_raw = (k % 50 - 10).astype(np.int16)
    signals = [
        Signal(x, t, name="x", unit="m"),
        Signal(tabi_raw, t, name="tabi_c", unit="degC", conversion=dict(TABI)),
        Signal(tab_raw, t, name="tab_gear", conversion=dict(TAB)),
        Signal(rtab_f_raw, t, name="rtab_f", unit="bar", conversion=dict(RTAB_F)),
        Signal(rtab_i_raw, t, name="rtab_i", conversion=dict(RTAB_I)),
        Signal((k % 3).astype(np.uint8), t, name="state", conversion=dict(TABX)),
        Signal(np.linspace(0, 1.2, N), t, name="band", conversion=dict(RTABX)),
        Signal(x, t, name="alg", conversion={"formula": "X * 2 + 1"}),
    ]
    mdf = MDF(version="4.10")
    mdf.header.start_time = datetime.datetime(2024, 5, 17, 9, 30, 15, tzinfo=datetime.timezone.utc)
    mdf.append(signals, acq_name="conv")
    path = OUT / "conversions.mf4"
    mdf.save(path, overwrite=True, compression=0)
    with MDF(path) as back:
        columns = [np.asarray(back.get(name).samples, dtype=np.float64)
                   for name in ["x", "tabi_c", "tab_gear", "rtab_f"]]
        asammdf_rtab_i = np.asarray(back.get("rtab_i").samples, dtype=np.float64)
        assert np.array_equal(np.asarray(back.get("rtab_i", raw=True).samples), rtab_i_raw)
    standard = rtab_int_standard(rtab_i_raw, RTAB_I)
    on_upper = np.isin(rtab_i_raw, [RTAB_I[f"upper_{i}"] for i in range(3)])
    assert np.array_equal(asammdf_rtab_i[on_upper], standard[on_upper])
    columns.append(standard)
    common.write_csv(OUT / "conversions.csv", ["x", "tabi_c", "tab_gear", "rtab_f", "rtab_i"],
                     columns, fs=FS)
    source = OUT / "SOURCE.txt"
    lines = [line for line in source.read_text().splitlines() if not line.startswith("conversions")]
    lines.append(f"conversions.mf4, conversions.csv: tests/data/rig/generate_mdf4_conversions.py "
                 f"with asammdf {asammdf.__version__} (numpy {np.__version__}).")
    source.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
