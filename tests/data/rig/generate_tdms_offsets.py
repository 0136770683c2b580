#!/usr/bin/env python3
"""Write tests/data/rig/tdms/offsets.tdms with nptdms (run from the repo root).

Four 1000 Hz channels in group "daq", copies of one signal `x` of common.py (1024 samples),
whose start times differ:
- `a`: wf_start_time T, wf_start_offset 0;
- `b`: T, offset 0.05 ms (a twentieth of a sample: combined as is);
- `c`: T, offset 0.28 ms (aligned onto a's time grid, or refused naming the offset);
- `d`: wf_start_time T + 0.28 ms, offset 0 (the same, told by the time stamp).
"""
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import common  # noqa: E402

import nptdms  # noqa: E402
from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter  # noqa: E402

OUT = pathlib.Path(__file__).parent / "tdms"
N = 1024


def main():
    _, x = common.signals()
    x = x[:N, 0].copy()
    start = np.datetime64("2024-05-17T09:30:15.000000000")
    later = start + np.timedelta64(280_000, "ns")
    objects = [RootObject({"name": "offsets"}), GroupObject("daq")]
    for name, t0, offset in [("a", start, 0.0), ("b", start, 0.05e-3), ("c", start, 0.28e-3),
                             ("d", later, 0.0)]:
        props = {"wf_increment": 0.001, "wf_start_time": t0, "wf_start_offset": offset,
                 "unit_string": "m"}
        objects.append(ChannelObject("daq", name, x, properties=props))
    with TdmsWriter(OUT / "offsets.tdms") as writer:
        writer.write_segment(objects)
    source = OUT / "SOURCE.txt"
    lines = [line for line in source.read_text().splitlines() if not line.startswith("offsets")]
    lines.append(f"offsets.tdms: tests/data/rig/generate_tdms_offsets.py with nptdms "
                 f"{nptdms.__version__} (numpy {np.__version__}).")
    source.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
