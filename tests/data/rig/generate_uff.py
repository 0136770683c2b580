#!/usr/bin/env python3
"""Universal file format dataset 58 / 58b fixtures, written by pyuff (run from the repository root).

Main fixtures (each with its CSV twin of the values the file holds):
- rig_ascii.uff: datasets 151 (header) and 164 (units), then the 5 channels as ASCII dataset 58
  time responses in double precision (pyuff writes 4 values of %20.11e a line). The twin holds
  the values as pyuff reads the written text back (the 12 significant digits the file stores).
- rig_binary.uff: the 5 channels as binary dataset 58b, little-endian IEEE f64: the exact samples.
- rig_mixed.uff: the first 1024 samples; channels alternate ASCII single precision (6 values of
  %13.5e a line) and binary 58b f64, with a units dataset and a frequency response function
  (function type 4, complex: not a time response, so a reader skips it) between them.

Corrupt fixtures, by byte surgery on small pyuff files (2 channels of 50 samples):
bad_magic.uff, truncated_ascii.uff, truncated_binary.uff, not_a_number.uff, short_record.uff
(a record that claims more values than it holds), short_record_binary.uff, nan_value.uff
(a NaN put in by surgery: pyuff writes NaN as 0).
"""
import pathlib
import sys

import numpy as np
import pyuff

here = pathlib.Path(__file__).parent
sys.path.insert(0, str(here))
from common import FS, NAMES, UNITS, signals, write_csv  # noqa: E402

out = here / "uff"
out.mkdir(exist_ok=True)

ID2 = "rig run 7, road profile B"
ID3 = "14-Mar-24 09:30:00"
ID4 = "load case 3"
ID5 = "NONE"


def header_151():
    return {
        "type": 151,
        "model_name": "rig fixture",
        "description": "five-channel test-rig recording",
        "db_app": "pyuff",
        "date_db_created": "14-Mar-24",
        "time_db_created": "09:30:00",
        "date_db_saved": "14-Mar-24",
        "time_db_saved": "09:30:00",
        "date_file_written": "14-Mar-24",
        "time_file_written": "09:30:00",
        "program": "generate_uff.py",
    }


def units_164():
    return {
        "type": 164,
        "units_code": 1,
        "units_description": "SI",
        "temp_mode": 2,
        "length": 1.0,
        "force": 1.0,
        "temp": 1.0,
        "temp_offset": 273.15,
    }


def time_response(k, name, unit, x, y, binary, single=False):
    d = {
        "type": 58,
        "binary": 1 if binary else 0,
        "id1": name,
        "id2": ID2,
        "id3": ID3,
        "id4": ID4,
        "id5": ID5,
        "func_type": 1,
        "func_id": k + 1,
        "rsp_ent_name": "RIG",
        "rsp_node": k + 1,
        "rsp_dir": 3,
        "ref_ent_name": "NONE",
        "ref_node": 0,
        "ref_dir": 0,
        "abscissa_spacing": 1,
        "abscissa_spec_data_type": 17,
        "abscissa_axis_lab": "Time",
        "abscissa_axis_units_lab": "s",
        "ordinate_spec_data_type": 1,
        "ordinate_axis_lab": name,
        "ordinate_axis_units_lab": unit,
        "orddenom_spec_data_type": 0,
        "data": np.asarray(y, dtype=np.float64),
        "x": np.asarray(x, dtype=np.float64),
    }
    if single:
        d["ord_data_type"] = 2
    return d


def frf(x):
    rng = np.random.default_rng(5)
    h = rng.standard_normal(len(x)) + 1j * rng.standard_normal(len(x))
    return {
        "type": 58,
        "binary": 0,
        "id1": "H engine_n/response_m",
        "func_type": 4,
        "rsp_node": 5,
        "rsp_dir": 3,
        "ref_node": 1,
        "ref_dir": 3,
        "abscissa_spacing": 1,
        "abscissa_spec_data_type": 18,
        "ordinate_spec_data_type": 12,
        "orddenom_spec_data_type": 13,
        "data": h,
        "x": np.asarray(x, dtype=np.float64),
    }


def fresh(path):
    path = pathlib.Path(path)
    if path.exists():
        path.unlink()
    return pyuff.UFF(str(path))


def read_back(path):
    """The 58 datasets as pyuff reads the written file: {id1: data}."""
    sets = pyuff.UFF(str(path)).read_sets()
    if isinstance(sets, dict):
        sets = [sets]
    return {s["id1"]: s for s in sets if s["type"] == 58}


def show_headers(path, n=16):
    raw = pathlib.Path(path).read_bytes()
    print(f"--- {path.name}: {len(raw)} bytes; first lines:")
    for line in raw.split(b"\n")[:n]:
        print("   |" + line[:90].decode("latin-1"))


t, x = signals()
cols = [x[:, k] for k in range(len(NAMES))]

# rig_ascii.uff: ASCII dataset 58, double precision (pyuff's default force_double).
path = out / "rig_ascii.uff"
uff = fresh(path)
uff.write_sets([header_151(), units_164()], mode="add")
uff.write_sets(
    [time_response(k, NAMES[k], UNITS[k], t, cols[k], binary=False) for k in range(len(NAMES))],
    mode="add",
)
show_headers(path)
back = read_back(path)
stored = []
for k, name in enumerate(NAMES):
    s = back[name]
    assert s["func_type"] == 1 and s["ord_data_type"] == 4 and s["abscissa_spacing"] == 1
    assert s["ordinate_axis_units_lab"] == UNITS[k], s["ordinate_axis_units_lab"]
    assert len(s["data"]) == len(t)
    assert abs(1.0 / s["abscissa_inc"] - FS) < 1e-9
    # The text holds 12 significant digits: the twin is what the text says, not the samples.
    assert np.max(np.abs(s["data"] - cols[k])) < 1e-10 and np.any(s["data"] != cols[k])
    stored.append(s["data"])
write_csv(out / "rig_ascii.csv", NAMES, stored)

# rig_binary.uff: dataset 58b, f64 in the machine's byte order (pyuff writes doubles only).
path = out / "rig_binary.uff"
uff = fresh(path)
uff.write_sets(
    [time_response(k, NAMES[k], UNITS[k], t, cols[k], binary=True) for k in range(len(NAMES))],
    mode="add",
)
show_headers(path, 3)
back = read_back(path)
for k, name in enumerate(NAMES):
    s = back[name]
    assert s["binary"] == 1 and s["byte_ordering"] == 1 and s["fp_format"] == 2
    assert s["n_bytes"] == 8 * len(t) and s["ord_data_type"] == 4
    assert np.array_equal(s["data"], cols[k])
write_csv(out / "rig_binary.csv", NAMES, cols)

# rig_mixed.uff: ASCII single precision and 58b channels in turn, and an FRF to be skipped.
M = 1024
tm = t[:M]
path = out / "rig_mixed.uff"
uff = fresh(path)
uff.write_sets([units_164()], mode="add")
for k in range(len(NAMES)):
    binary = k % 2 == 1
    d = time_response(k, NAMES[k], UNITS[k], tm, cols[k][:M], binary=binary, single=not binary)
    if binary:
        d["ord_data_type"] = 4
    uff.write_sets([d], mode="add", force_double=False)
    if k == 1:
        uff.write_sets([frf(np.arange(M // 2 + 1) * FS / M)], mode="add")
show_headers(path, 14)
back = read_back(path)
stored = []
for k, name in enumerate(NAMES):
    s = back[name]
    assert s["ord_data_type"] == (4 if k % 2 else 2) and len(s["data"]) == M
    if k % 2:
        assert np.array_equal(s["data"], cols[k][:M])
    else:
        assert np.max(np.abs(s["data"] - cols[k][:M])) < 1e-4
    stored.append(s["data"])
write_csv(out / "rig_mixed.csv", NAMES, stored)


# Corrupt fixtures: small files (2 channels of 50 samples), then byte surgery.
S = 50


def small(path, binary, data=None):
    uff = fresh(path)
    for k in range(2):
        y = cols[k][:S] if data is None else data[k]
        uff.write_sets([time_response(k, NAMES[k], UNITS[k], t[:S], y, binary=binary)], mode="add")
    return pathlib.Path(path).read_bytes()


def write(name, raw):
    (out / name).write_bytes(raw)


def line_start(raw, record, k):
    """Byte offset of line k (0 = the '    58' id line) of the record-th (0-based) dataset 58."""
    pos = 0
    for _ in range(record + 1):
        pos = raw.index(b"\n    58", pos) + 1
    for _ in range(k):
        pos = raw.index(b"\n", pos) + 1
    return pos


def data_start(raw, record):
    """Byte offset of the first data byte of the record-th dataset 58 (after records 1-11)."""
    return line_start(raw, record, 12)


ascii_small = small(out / "_small_ascii.uff", binary=False)
binary_small = small(out / "_small_binary.uff", binary=True)
(out / "_small_ascii.uff").unlink()
(out / "_small_binary.uff").unlink()

# Not a UFF file at all: a different first line.
write("bad_magic.uff", b"PK\x03\x04 this is no universal file\n" + ascii_small[7:])

# ASCII cut in the middle of the second record's data: 12 complete lines (48 samples)
# and half of the 13th line.
start = data_start(ascii_small, 1)
cut = start + 12 * 81 + 30
write("truncated_ascii.uff", ascii_small[:cut])

# Binary cut in the middle of the second record's data: 20 complete f64 and 4 bytes more.
start = data_start(binary_small, 1)
write("truncated_binary.uff", binary_small[: start + 20 * 8 + 4])

# A non-number in a data line: the 3rd value of the 5th data line of the first record
# (sample index 18) becomes letters of the same width.
start = data_start(ascii_small, 0)
line = start + 4 * 81
field = line + 2 * 20
bad = bytearray(ascii_small)
bad[field : field + 20] = b"       1.2345six7e-1"
write("not_a_number.uff", bytes(bad))

# A record that claims more values than it holds: record 7 of the second record says 60.
raw = bytearray(ascii_small)
rec7 = line_start(ascii_small, 1, 7)
assert raw[rec7 + 10 : rec7 + 20] == b"        50", raw[rec7 : rec7 + 30]
raw[rec7 + 10 : rec7 + 20] = b"        60"
write("short_record.uff", bytes(raw))

raw = bytearray(binary_small)
rec7 = line_start(binary_small, 0, 7)
assert raw[rec7 + 10 : rec7 + 20] == b"        50", raw[rec7 : rec7 + 30]
raw[rec7 + 10 : rec7 + 20] = b"        60"
write("short_record_binary.uff", bytes(raw))

# A NaN sample: pyuff itself writes NaN as 0 (np.nan_to_num), so the second channel's
# sample 7 becomes 'nan' by surgery, in the field width and form '%20.11e' gives NaN.
raw = bytearray(ascii_small)
field = data_start(ascii_small, 1) + 1 * 81 + 3 * 20
assert raw[field : field + 20] == b"%20.11e" % cols[1][7], raw[field : field + 20]
raw[field : field + 20] = b"%20.11e" % np.nan
write("nan_value.uff", bytes(raw))

for name in ["not_a_number.uff", "short_record.uff"]:
    show_headers(out / name, 0)

(out / "SOURCE.txt").write_text(
    f"""Written by tests/data/rig/generate_uff.py with pyuff {pyuff.__version__} (https://github.com/ladisk/pyuff)
and numpy {np.__version__}; samples from tests/data/rig/common.py (signals(), {len(t)} samples at {FS:g} Hz).

rig_ascii.uff   datasets 151 and 164, then 5 ASCII dataset 58 time responses (function type 1),
                real double precision (ordinate data type 4), 4 values of %20.11e per line.
                rig_ascii.csv: the values the text stores, as pyuff reads them back.
rig_binary.uff  5 dataset 58b time responses, little-endian IEEE 754 f64 (pyuff writes 58b data
                as doubles only; its single-precision 58b header states 4 bytes a value but it
                still writes 8, so no f32 58b fixture comes from pyuff). rig_binary.csv: exact.
rig_mixed.uff   first 1024 samples: dataset 164, then channels 1, 3, 5 as ASCII single precision
                (ordinate data type 2, 6 values of %13.5e per line) and channels 2, 4 as 58b f64,
                with a complex frequency response function (function type 4) after channel 2.
                rig_mixed.csv: the values the file stores, as pyuff reads them back.

Corrupt fixtures, by byte surgery on pyuff files of 2 channels x 50 samples:
bad_magic.uff            the first line is not '    -1'
truncated_ascii.uff      ends inside line 13 of the second record's data (48 complete samples)
truncated_binary.uff     ends 4 bytes into the second record's 21st f64 (20 complete samples)
not_a_number.uff         first record, data line 5, 3rd value (sample 18) is '1.2345six7e-1'
short_record.uff         second record's record 7 claims 60 values; it holds 50
short_record_binary.uff  first 58b record's record 7 claims 60 values; its 400 bytes hold 50
nan_value.uff            second record's sample 7 is 'nan' (pyuff writes NaN as 0, so by surgery)
"""
)
print("wrote", sorted(p.name for p in out.iterdir()))
