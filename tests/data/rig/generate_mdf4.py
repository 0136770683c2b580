#!/usr/bin/env python3
"""Write the ASAM MDF 4 rig fixtures in tests/data/rig/mdf4/ with asammdf (run from the repo root).

Good files (each with its CSV twin of the values the file holds, as asammdf decodes them):
- rig_uncompressed.mf4, rig_deflate.mf4, rig_transposed.mf4: the five rig channels as f64 in
  one channel group at 1000 Hz, saved with compression 0, 1 (deflate) and 2 (transposed
  deflate); a small write fragment size makes asammdf split the data into several DT/DZ
  blocks under a DL list (under an HL header list when compressed). Twin: rig.csv.
- linear.mf4: an i16 channel with a linear conversion. Twin: linear.csv.
- rational.mf4: a u16 channel with a rational conversion. Twin: rational.csv.
- two_rates.mf4: two channel groups, 1000 Hz ("fast") and 500 Hz ("slow"). Twins:
  two_rates_fast.csv, two_rates_slow.csv (each with its own time column).
- nonuniform.mf4: time stamps at 1000 Hz with one jump (no sample rate can be told).
- small_uncompressed.mf4 and small_deflate.mf4: the rig channels, 512 samples (the base of
  the corrupt files). Twin: small.csv.

Corrupt files (byte surgery on the small files):
- bad_magic.mf4: the ID block's file identifier is not "MDF     ".
- truncated.mf4: the data block is moved to the end of the file and the file is cut inside
  it, after 300 complete records (and part of the next).
- broken_dz.mf4: bytes inside the second DZ block's deflate stream are overwritten.
- link_past_eof.mf4: the first channel's name link points past the end of the file.
"""
import datetime
import pathlib
import struct
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import common  # noqa: E402

import asammdf  # noqa: E402
from asammdf import MDF, Signal  # noqa: E402

OUT = pathlib.Path(__file__).parent / "mdf4"
START = datetime.datetime(2024, 5, 17, 9, 30, 15, tzinfo=datetime.timezone.utc)


def new_mdf(comment):
    mdf = MDF(version="4.10")
    mdf.header.start_time = START
    mdf.header.comment = comment
    mdf.header.author = "rig bench 3"
    mdf.header.project = "miso"
    return mdf


def rig_signals(t, x):
    return [
        Signal(samples=x[:, k].astype(np.float64), timestamps=t, name=name, unit=unit)
        for k, (name, unit) in enumerate(zip(common.NAMES, common.UNITS))
    ]


def read_back(path, names, group=None):
    """The physical values asammdf decodes from `path` (the twin's columns)."""
    with MDF(path) as mdf:
        cols = []
        for name in names:
            if group is None:
                sig = mdf.get(name)
            else:
                sig = mdf.get(name, group=group)
            cols.append(np.asarray(sig.samples, dtype=np.float64))
        return cols


def links_of(data, addr):
    """The links of the block at `addr`."""
    count = struct.unpack_from("<Q", data, addr + 16)[0]
    return list(struct.unpack_from("<%dQ" % count, data, addr + 24))


def first_dg(data):
    return links_of(data, 64)[0]


def write_rig():
    t, x = common.signals()
    for compression, name in [(0, "rig_uncompressed"), (1, "rig_deflate"), (2, "rig_transposed")]:
        mdf = new_mdf("Rig run 17: five channels at 1000 Hz")
        # 64 KiB fragments: the 4096 records of 48 bytes go to four data blocks.
        mdf.configure(write_fragment_size=64 * 1024)
        mdf.append(rig_signals(t, x), comment="rig channels")
        path = OUT / f"{name}.mf4"
        mdf.save(path, overwrite=True, compression=compression)
        mdf.close()
        back = read_back(path, common.NAMES)
        assert all(np.array_equal(b, x[:, k]) for k, b in enumerate(back))
        describe_data(path)
    common.write_csv(OUT / "rig.csv", common.NAMES, [x[:, k] for k in range(5)])


def describe_data(path):
    """Print the data block chain of the first data group (to check the DL/DZ layout)."""
    data = path.read_bytes()
    dg = first_dg(data)
    addr = links_of(data, dg)[2]
    chain = []
    while addr:
        kind = data[addr : addr + 4].decode()
        chain.append(kind)
        if kind == "##HL":
            addr = links_of(data, addr)[0]
        elif kind == "##DL":
            links = links_of(data, addr)
            chain.append("[" + ",".join(data[a : a + 4].decode() for a in links[1:]) + "]")
            addr = links[0]
        else:
            break
    print(f"  {path.name}: {' '.join(chain)}")


def write_linear():
    n = 2048
    t = np.arange(n) / 1000.0
    rng = np.random.default_rng(5)
    raw = rng.integers(-30000, 30000, n).astype(np.int16)
    sig = Signal(
        samples=raw,
        timestamps=t,
        name="strain",
        unit="um/m",
        conversion={"a": 0.125, "b": -3.5},
    )
    mdf = new_mdf("Strain gauge, i16 counts with a linear conversion")
    mdf.append([sig])
    path = OUT / "linear.mf4"
    mdf.save(path, overwrite=True, compression=0)
    mdf.close()
    (phys,) = read_back(path, ["strain"])
    assert np.array_equal(phys, 0.125 * raw.astype(np.float64) - 3.5)
    common.write_csv(OUT / "linear.csv", ["strain"], [phys])


def write_rational():
    n = 2048
    t = np.arange(n) / 1000.0
    rng = np.random.default_rng(6)
    raw = rng.integers(0, 4000, n).astype(np.uint16)
    conv = {"P1": 0.0, "P2": 2.5, "P3": 10.0, "P4": 0.0, "P5": 0.0, "P6": 4.0}
    sig = Signal(samples=raw, timestamps=t, name="pressure", unit="bar", conversion=conv)
    mdf = new_mdf("Pressure, u16 counts with a rational conversion")
    mdf.append([sig])
    path = OUT / "rational.mf4"
    mdf.save(path, overwrite=True, compression=0)
    mdf.close()
    (phys,) = read_back(path, ["pressure"])
    x = raw.astype(np.float64)
    expect = (0.0 * x * x + 2.5 * x + 10.0) / (0.0 * x * x + 0.0 * x + 4.0)
    assert np.array_equal(phys, expect)
    common.write_csv(OUT / "rational.csv", ["pressure"], [phys])


def write_two_rates():
    t, x = common.signals(n=2048)
    mdf = new_mdf("Two channel groups at 1000 Hz and 500 Hz")
    fast = [
        Signal(samples=x[:, 0], timestamps=t, name="engine_n", unit="N"),
        Signal(samples=x[:, 4], timestamps=t, name="response_m", unit="m"),
    ]
    mdf.append(fast, acq_name="fast")
    t_slow = np.arange(1024) / 500.0
    slow = [Signal(samples=x[::2, 1].copy(), timestamps=t_slow, name="road_m", unit="m")]
    mdf.append(slow, acq_name="slow")
    path = OUT / "two_rates.mf4"
    mdf.save(path, overwrite=True, compression=1)
    mdf.close()
    fast_back = read_back(path, ["engine_n", "response_m"], group=0)
    slow_back = read_back(path, ["road_m"], group=1)
    common.write_csv(OUT / "two_rates_fast.csv", ["engine_n", "response_m"], fast_back)
    common.write_csv(OUT / "two_rates_slow.csv", ["road_m"], slow_back, fs=500.0)


def write_nonuniform():
    n = 1000
    t = np.arange(n) / 1000.0
    t[600:] += 0.0005  # one step of 1.5 ms between samples 599 and 600
    rng = np.random.default_rng(7)
    sig = Signal(samples=rng.standard_normal(n), timestamps=t, name="accel", unit="m/s^2")
    mdf = new_mdf("One gap in the time stamps")
    mdf.append([sig])
    mdf.save(OUT / "nonuniform.mf4", overwrite=True, compression=0)
    mdf.close()


def write_small():
    t, x = common.signals(n=512)
    for compression, name in [(0, "small_uncompressed"), (1, "small_deflate")]:
        mdf = new_mdf("Small rig run")
        if compression:
            # Two DZ blocks under a DL (the second is the one broken_dz.mf4 breaks).
            mdf.configure(write_fragment_size=16 * 1024)
        mdf.append(rig_signals(t, x))
        mdf.save(OUT / f"{name}.mf4", overwrite=True, compression=compression)
        mdf.close()
        describe_data(OUT / f"{name}.mf4")
    common.write_csv(OUT / "small.csv", common.NAMES, [x[:, k] for k in range(5)])


def write_corrupt():
    good = (OUT / "small_uncompressed.mf4").read_bytes()

    bad = bytearray(good)
    bad[0:8] = b"MDX     "
    (OUT / "bad_magic.mf4").write_bytes(bytes(bad))

    # Truncated: move the DT block to the end, as a logger that writes metadata first
    # leaves it, and cut the file after 300 complete records and 20 bytes of the next.
    data = bytearray(good)
    dg = first_dg(data)
    dt = links_of(data, dg)[2]
    assert data[dt : dt + 4] == b"##DT", data[dt : dt + 4]
    length = struct.unpack_from("<Q", data, dt + 8)[0]
    block = bytes(data[dt : dt + length])
    data[dt : dt + length] = b"\0" * length
    data += b"\0" * (-len(data) % 8)
    new_dt = len(data)
    data += block
    struct.pack_into("<Q", data, dg + 24 + 2 * 8, new_dt)
    record = 6 * 8
    (OUT / "truncated.mf4").write_bytes(bytes(data[: new_dt + 24 + 300 * record + 20]))

    # Broken DZ: overwrite 16 bytes in the middle of the second DZ block's deflate stream.
    data = bytearray((OUT / "small_deflate.mf4").read_bytes())
    dg = first_dg(data)
    hl = links_of(data, dg)[2]
    assert data[hl : hl + 4] == b"##HL"
    dl = links_of(data, hl)[0]
    dz = links_of(data, dl)[2]
    assert data[dz : dz + 4] == b"##DZ"
    zip_size = struct.unpack_from("<Q", data, dz + 40)[0]
    mid = dz + 48 + zip_size // 2
    data[mid : mid + 16] = bytes((b ^ 0x5A) for b in data[mid : mid + 16])
    (OUT / "broken_dz.mf4").write_bytes(bytes(data))

    # Link past the end: the first channel's name (cn_tx_name, its third link).
    data = bytearray(good)
    cg = links_of(data, first_dg(data))[1]
    cn = links_of(data, cg)[1]
    struct.pack_into("<Q", data, cn + 24 + 2 * 8, len(data) + 4096)
    (OUT / "link_past_eof.mf4").write_bytes(bytes(data))


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    write_rig()
    write_linear()
    write_rational()
    write_two_rates()
    write_nonuniform()
    write_small()
    write_corrupt()
    (OUT / "SOURCE.txt").write_text(
        f"Written by tests/data/rig/generate_mdf4.py with asammdf {asammdf.__version__} "
        f"(numpy {np.__version__}); corrupt files by byte surgery on the small files.\n"
    )


if __name__ == "__main__":
    main()
