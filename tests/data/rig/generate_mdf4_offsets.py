#!/usr/bin/env python3
"""Write tests/data/rig/mdf4/offsets.mf4 with asammdf (run from the repo root).

Three channel groups at 1000 Hz, 1024 samples each, holding copies of one signal `x` of
common.py whose time masters start at different times, as a CAN logger writes them:
- `a` (group "a") starts at t = 0;
- `b` (group "b") at t = 0.05 ms (a twentieth of a sample: combined as is);
- `c` (group "c") at t = 0.28 ms (0.28 samples: aligned onto a's time grid, or refused
  naming the offset).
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
N = 1024
FS = 1000.0


def main():
    _, x = common.signals()
    x = x[:N, 0].copy()
    mdf = MDF(version="4.10")
    mdf.header.start_time = datetime.datetime(2024, 5, 17, 9, 30, 15, tzinfo=datetime.timezone.utc)
    for name, start in [("a", 0.0), ("b", 0.05e-3), ("c", 0.28e-3)]:
        t = start + np.arange(N) / FS
        mdf.append([Signal(x, t, name=name, unit="m")], acq_name=name)
    path = OUT / "offsets.mf4"
    mdf.save(path, overwrite=True, compression=0)
    with MDF(path) as back:
        for name, start in [("a", 0.0), ("b", 0.05e-3), ("c", 0.28e-3)]:
            assert back.get(name).timestamps[0] == start
    source = OUT / "SOURCE.txt"
    lines = [line for line in source.read_text().splitlines() if not line.startswith("offsets")]
    lines.append(f"offsets.mf4: tests/data/rig/generate_mdf4_offsets.py with asammdf "
                 f"{asammdf.__version__} (numpy {np.__version__}).")
    source.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
