#!/usr/bin/env python3
"""Write the NI TDMS fixtures in tests/data/rig/tdms (run from the repository root).

Files written with nptdms' TdmsWriter (the format's third-party writer):
  rig.tdms      group "rig": the 5 common channels as f64 at 1000 Hz, in 3 segments,
                with file and group properties (twin rig.csv)
  mixed.tdms    groups "bench" (f64) and "daq" (an i16 channel with NI linear scaling
                properties, an f32 channel), 3 segments (twin mixed.csv)
  rates.tdms    group "fast" at 1000 Hz and group "slow" at 500 Hz, 4 segments
                (twins rates_fast.csv, rates_slow.csv)
  types.tdms    one channel of each of i8 i16 i32 i64 u8 u16 u32 u64 f32 f64, 2 segments
                (twin types.csv)

nptdms writes neither interleaved nor big-endian data, nor segments that reuse a previous
raw-data index, carry the object list over or hold several chunks, nor DAQmx raw data. Those
files are built byte by byte below (`Segment`, following NI's published TDMS layout) and each
is read back with nptdms' TdmsFile, which must return exactly the values of the twin:
  interleaved.tdms  interleaved f64/i16 (scaled)/f32 rows, several chunks per segment, a
                    segment without metadata, a segment whose indexes all reuse the previous
                    ones (twin interleaved.csv)
  reuse.tdms        raw-data index reuse (0x00000000), "no data" (0xFFFFFFFF), object list
                    carried over (kTocNewObjList off), a segment without metadata, several
                    chunks per segment (twin reuse.csv)
  types_be.tdms     the channels of types.tdms, big-endian, two chunks in one segment
                    (twin types.csv)

Broken files, by byte surgery on a good file or built by hand:
  bad_magic.tdms    types.tdms whose first four bytes are not "TDSm"
  truncated.tdms    rig.tdms cut in the middle of its last segment's raw data
  bad_length.tdms   types.tdms whose first segment's raw-data offset points past the
                    segment's end
  daqmx.tdms        a DAQmx raw-data segment (format-changing scaler), as NI DAQmx writes
"""
import pathlib
import struct
import sys

import numpy as np
import nptdms
from nptdms import ChannelObject, GroupObject, RootObject, TdmsFile, TdmsWriter

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from common import FS, N, NAMES, UNITS, signals, write_csv  # noqa: E402

OUT = pathlib.Path(__file__).parent / "tdms"
START = np.datetime64("2024-05-17T09:30:00.250000", "us")


def channel_props(unit, fs):
    return {
        "unit_string": unit,
        "wf_increment": 1.0 / fs,
        "wf_start_offset": 0.0,
        "wf_start_time": START,
    }


def segments_of(n, lengths):
    edges = np.cumsum([0] + list(lengths))
    assert edges[-1] == n
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def write_rig():
    _, x = signals()
    with TdmsWriter(str(OUT / "rig.tdms")) as w:
        for k, s in enumerate(segments_of(N, [1500, 1500, 1096])):
            objects = []
            if k == 0:
                objects.append(RootObject({
                    "name": "rig run 11",
                    "author": "miso test fixtures",
                    "description": "four correlated inputs and a linear response",
                    "datetime": START,
                }))
                objects.append(GroupObject("rig", {"description": "five rig channels at 1000 Hz"}))
            for j, (name, unit) in enumerate(zip(NAMES, UNITS)):
                props = channel_props(unit, FS) if k == 0 else {}
                objects.append(ChannelObject("rig", name, x[s, j], props))
            w.write_segment(objects)
    write_csv(OUT / "rig.csv", NAMES, [x[:, j] for j in range(5)])
    return x


SLOPE = 0.0005
INTERCEPT = 0.125


def scaling_props(slope, intercept):
    return {
        "NI_Scaling_Status": "unscaled",
        "NI_Number_Of_Scales": 1,
        "NI_Scale[0]_Scale_Type": "Linear",
        "NI_Scale[0]_Linear_Slope": slope,
        "NI_Scale[0]_Linear_Y_Intercept": intercept,
        "NI_Scale[0]_Linear_Input_Source": np.uint32(0xFFFFFFFF),
    }


def write_mixed(x):
    engine, road, roll, torque = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    road_raw = np.clip(np.round(road / SLOPE), -32768, 32767).astype(np.int16)
    road_scaled = road_raw.astype(np.float64) * SLOPE + INTERCEPT
    roll32 = roll.astype(np.float32)
    with TdmsWriter(str(OUT / "mixed.tdms")) as w:
        for k, s in enumerate(segments_of(N, [1000, 2000, 1096])):
            first = k == 0
            objects = []
            if first:
                objects.append(RootObject({"name": "two groups", "author": "miso test fixtures"}))
                objects.append(GroupObject("bench", {"description": "f64 channels"}))
                objects.append(GroupObject("daq", {"description": "i16 scaled and f32"}))
            objects.append(ChannelObject("bench", "engine_n", engine[s],
                                         channel_props("N", FS) if first else {}))
            objects.append(ChannelObject("bench", "torque_nm", torque[s],
                                         channel_props("N m", FS) if first else {}))
            props = {**channel_props("m", FS), **scaling_props(SLOPE, INTERCEPT)} if first else {}
            objects.append(ChannelObject("daq", "road_m", road_raw[s], props))
            objects.append(ChannelObject("daq", "roll_rad", roll32[s],
                                         channel_props("rad", FS) if first else {}))
            w.write_segment(objects)
    f = TdmsFile.read(str(OUT / "mixed.tdms"))
    assert np.array_equal(f["daq"]["road_m"][:], road_scaled), "nptdms scales differently"
    write_csv(OUT / "mixed.csv", ["engine_n", "torque_nm", "road_m", "roll_rad"],
              [engine, torque, road_scaled, roll32.astype(np.float64)])


def write_rates(x):
    _, slow = signals(n=N // 2, fs=FS / 2, seed=23)
    fast_cols = [x[:, 0], x[:, 4]]
    road_slow = slow[:, 1]
    fast_segs = segments_of(N, [1024] * 4)
    slow_segs = segments_of(N // 2, [512] * 4)
    with TdmsWriter(str(OUT / "rates.tdms")) as w:
        for k, (sf, ss) in enumerate(zip(fast_segs, slow_segs)):
            first = k == 0
            objects = []
            if first:
                objects.append(RootObject({"name": "two rates"}))
            objects.append(ChannelObject("fast", "engine_n", fast_cols[0][sf],
                                         channel_props("N", FS) if first else {}))
            objects.append(ChannelObject("fast", "response_m", fast_cols[1][sf],
                                         channel_props("m", FS) if first else {}))
            objects.append(ChannelObject("slow", "road_m", road_slow[ss],
                                         channel_props("m", FS / 2) if first else {}))
            w.write_segment(objects)
    write_csv(OUT / "rates_fast.csv", ["engine_n", "response_m"], fast_cols)
    write_csv(OUT / "rates_slow.csv", ["road_m"], [road_slow], fs=FS / 2)


TYPES = [
    ("i8", np.int8, 1), ("i16", np.int16, 2), ("i32", np.int32, 3), ("i64", np.int64, 4),
    ("u8", np.uint8, 5), ("u16", np.uint16, 6), ("u32", np.uint32, 7), ("u64", np.uint64, 8),
    ("f32", np.float32, 9), ("f64", np.float64, 10),
]
TYPES_N = 64


def type_values():
    rng = np.random.default_rng(5)
    cols = {}
    for name, dt, _ in TYPES:
        if np.issubdtype(dt, np.integer):
            info = np.iinfo(dt)
            v = rng.integers(info.min, info.max, size=TYPES_N, dtype=dt, endpoint=True)
            v[0], v[1], v[2] = info.min, info.max, 0
        else:
            v = (rng.standard_normal(TYPES_N) * 1e3).astype(dt)
            v[0], v[1] = np.finfo(dt).max, np.finfo(dt).tiny
        cols[name] = v
    return cols


def write_types():
    cols = type_values()
    with TdmsWriter(str(OUT / "types.tdms")) as w:
        for k, s in enumerate(segments_of(TYPES_N, [40, 24])):
            w.write_segment([
                ChannelObject("types", name, cols[name][s],
                              {"wf_increment": 1.0 / FS} if k == 0 else {})
                for name, _, _ in TYPES
            ])
    write_csv(OUT / "types.csv", [t[0] for t in TYPES],
              [cols[t[0]].astype(np.float64) for t in TYPES])
    return cols


# --- hand-built segments -----------------------------------------------------------------

K_META, K_RAW, K_NEWLIST, K_INTERLEAVED, K_BIG, K_DAQMX = 1 << 1, 1 << 3, 1 << 2, 1 << 5, 1 << 6, 1 << 7
NO_DATA = "no data"
REUSE = "reuse"


def tdms_string(s, e):
    b = s.encode("utf-8")
    return struct.pack(e + "I", len(b)) + b


def tdms_property(name, value, e):
    if isinstance(value, str):
        body = struct.pack(e + "I", 0x20) + tdms_string(value, e)
    elif isinstance(value, float):
        body = struct.pack(e + "Id", 10, value)
    elif isinstance(value, int):
        body = struct.pack(e + "Ii", 3, value)
    else:
        raise TypeError(value)
    return tdms_string(name, e) + body


class Segment:
    """One TDMS segment: lead-in, optional metadata, raw bytes."""

    def __init__(self, flags, objects, raw, big=False):
        self.e = ">" if big else "<"
        self.flags = flags | (K_BIG if big else 0)
        self.objects = objects  # [(path, index, props)], index: (type code, count) | NO_DATA | REUSE
        self.raw = raw

    def metadata(self):
        e = self.e
        if not self.flags & K_META:
            return b""
        out = struct.pack(e + "I", len(self.objects))
        for path, index, props in self.objects:
            out += tdms_string(path, e)
            if index == NO_DATA:
                out += struct.pack(e + "I", 0xFFFFFFFF)
            elif index == REUSE:
                out += struct.pack(e + "I", 0)
            else:
                code, count = index
                out += struct.pack(e + "IIIQ", 20, code, 1, count)
            out += struct.pack(e + "I", len(props))
            for name, value in props.items():
                out += tdms_property(name, value, e)
        return out

    def bytes(self):
        meta = self.metadata()
        lead = b"TDSm" + struct.pack("<I", self.flags)
        lead += struct.pack(self.e + "IQQ", 4713, len(meta) + len(self.raw), len(meta))
        return lead + meta + self.raw


def write_segments(path, segments):
    path.write_bytes(b"".join(s.bytes() for s in segments))


def chan(group, name):
    return "/'%s'/'%s'" % (group.replace("'", "''"), name.replace("'", "''"))


def le(v, dt, e="<"):
    return np.asarray(v, dtype=np.dtype(dt).newbyteorder(e)).tobytes()


def write_interleaved(x):
    """Rows of (f64, i16 scaled, f32); chunks of 512 rows."""
    rows = 3072
    engine = x[:rows, 0]
    code = np.clip(np.round(x[:rows, 1] / SLOPE), -32768, 32767).astype(np.int16)
    code_scaled = code.astype(np.float64) * SLOPE + INTERCEPT
    roll32 = x[:rows, 2].astype(np.float32)
    row_dtype = np.dtype([("a", "<f8"), ("b", "<i2"), ("c", "<f4")])

    def raw(a, b):
        r = np.empty(b - a, dtype=row_dtype)
        r["a"], r["b"], r["c"] = engine[a:b], code[a:b], roll32[a:b]
        return r.tobytes()

    chunk = 512
    inter = K_RAW | K_INTERLEAVED
    root = ("/", NO_DATA, {"name": "interleaved rows", "author": "miso test fixtures"})
    group = ("/'inter'", NO_DATA, {"description": "f64, scaled i16 and f32 interleaved"})
    props = lambda unit: {"unit_string": unit, "wf_increment": 1.0 / FS}  # noqa: E731
    segs = [
        # Two chunks of 512 rows: the index gives 512 values per channel.
        Segment(K_META | K_NEWLIST | inter, [
            root, group,
            (chan("inter", "engine_n"), (10, chunk), props("N")),
            (chan("inter", "road_m"), (2, chunk),
             {**props("m"), "NI_Scaling_Status": "unscaled", "NI_Number_Of_Scales": 1,
              "NI_Scale[0]_Scale_Type": "Linear", "NI_Scale[0]_Linear_Slope": SLOPE,
              "NI_Scale[0]_Linear_Y_Intercept": INTERCEPT}),
            (chan("inter", "roll_rad"), (9, chunk), props("rad")),
        ], raw(0, 1024)),
        # No metadata: everything as the previous segment, three chunks.
        Segment(inter, None, raw(1024, 2560)),
        # Metadata, object list carried over, every index reused; one chunk.
        Segment(K_META | inter, [
            (chan("inter", "engine_n"), REUSE, {}),
            (chan("inter", "road_m"), REUSE, {}),
            (chan("inter", "roll_rad"), REUSE, {}),
        ], raw(2560, 3072)),
    ]
    write_segments(OUT / "interleaved.tdms", segs)
    f = TdmsFile.read(str(OUT / "interleaved.tdms"))
    assert np.array_equal(f["inter"]["engine_n"][:], engine)
    assert np.array_equal(f["inter"]["road_m"][:], code_scaled)
    assert np.array_equal(f["inter"]["roll_rad"][:], roll32)
    write_csv(OUT / "interleaved.csv", ["engine_n", "road_m", "roll_rad"],
              [engine, code_scaled, roll32.astype(np.float64)])


def write_reuse(x):
    """a: f64 100/chunk; b: i32 200/chunk (first segment only); c: u16 200/chunk (later)."""
    a = x[:400, 3]
    b = np.round(x[:400, 4] * 1e6).astype(np.int32)
    c = (np.arange(400, dtype=np.int64) * 163 % 65536).astype(np.uint16)
    p = {"wf_increment": 1.0 / FS}
    segs = [
        # Two chunks, each a[100] then b[200].
        Segment(K_META | K_NEWLIST | K_RAW, [
            ("/", NO_DATA, {"name": "index reuse"}),
            (chan("g", "a"), (10, 100), {**p, "unit_string": "N m"}),
            (chan("g", "b"), (3, 200), {**p, "unit_string": "um"}),
        ], le(a[0:100], "f8") + le(b[0:200], "i4") + le(a[100:200], "f8") + le(b[200:400], "i4")),
        # The list carries over: a reuses its index, b has no data, c is appended.
        Segment(K_META | K_RAW, [
            (chan("g", "a"), REUSE, {}),
            (chan("g", "b"), NO_DATA, {}),
            (chan("g", "c"), (6, 200), {**p, "unit_string": "count"}),
        ], le(a[200:300], "f8") + le(c[0:200], "u2")),
        # No metadata: as the previous segment.
        Segment(K_RAW, None, le(a[300:400], "f8") + le(c[200:400], "u2")),
    ]
    write_segments(OUT / "reuse.tdms", segs)
    f = TdmsFile.read(str(OUT / "reuse.tdms"))
    assert np.array_equal(f["g"]["a"][:], a)
    assert np.array_equal(f["g"]["b"][:], b)
    assert np.array_equal(f["g"]["c"][:], c)
    write_csv(OUT / "reuse.csv", ["a", "b", "c"],
              [a, b.astype(np.float64), c.astype(np.float64)])


def write_types_be(cols):
    half = TYPES_N // 2
    objects = [(chan("types", name), (code, half), {"wf_increment": 1.0 / FS})
               for name, _, code in TYPES]
    raw = b""
    for part in (slice(0, half), slice(half, TYPES_N)):
        for name, dt, _ in TYPES:
            raw += le(cols[name][part], dt, ">")
    write_segments(OUT / "types_be.tdms", [Segment(K_META | K_NEWLIST | K_RAW, objects, raw, big=True)])
    f = TdmsFile.read(str(OUT / "types_be.tdms"))
    for name, _, _ in TYPES:
        assert np.array_equal(f["types"][name][:], cols[name]), name


def write_daqmx():
    """One channel of DAQmx raw data: i16 samples behind a format-changing scaler."""
    n = 16
    e = "<"
    meta = struct.pack(e + "I", 2)
    meta += tdms_string("/'Dev1'", e) + struct.pack(e + "II", 0xFFFFFFFF, 0)
    meta += tdms_string(chan("Dev1", "ai0"), e)
    meta += struct.pack(e + "I", 0x00001269)  # format-changing scaler
    meta += struct.pack(e + "IIQ", 0xFFFFFFFF, 1, n)  # DAQmx raw type, dimension, values
    meta += struct.pack(e + "I", 1)  # one scaler
    meta += struct.pack(e + "IIIII", 2, 0, 0, 0, 0)  # i16, buffer 0, byte 0, format, scale id
    meta += struct.pack(e + "II", 1, 2)  # one raw data width: 2 bytes
    meta += struct.pack(e + "I", 0)  # no properties
    raw = le(np.arange(n) * 10, "i2")
    flags = K_META | K_NEWLIST | K_RAW | K_DAQMX
    lead = b"TDSm" + struct.pack("<IIQQ", flags, 4713, len(meta) + len(raw), len(meta))
    (OUT / "daqmx.tdms").write_bytes(lead + meta + raw)
    f = TdmsFile.read(str(OUT / "daqmx.tdms"))
    unscaled = f["Dev1"]["ai0"].read_data(scaled=False)
    assert np.array_equal(unscaled[0], np.arange(n) * 10), unscaled


def write_broken():
    small = (OUT / "types.tdms").read_bytes()
    (OUT / "bad_magic.tdms").write_bytes(b"TDSx" + small[4:])
    next_offset, raw_offset = struct.unpack("<QQ", small[12:28])
    broken = bytearray(small)
    broken[20:28] = struct.pack("<Q", next_offset + 8)
    (OUT / "bad_length.tdms").write_bytes(bytes(broken))

    good = (OUT / "rig.tdms").read_bytes()

    # Segment starts: walk the lead-ins.
    starts, pos = [], 0
    while pos < len(good):
        starts.append(pos)
        next_offset, raw_offset = struct.unpack("<QQ", good[pos + 12:pos + 28])
        pos += 28 + next_offset
    last = starts[-1]
    next_offset, raw_offset = struct.unpack("<QQ", good[last + 12:last + 28])
    data_start = last + 28 + raw_offset
    cut = data_start + (next_offset - raw_offset) // 2 + 3
    (OUT / "truncated.tdms").write_bytes(good[:cut])


def main():
    OUT.mkdir(exist_ok=True)
    x = write_rig()
    write_mixed(x)
    write_rates(x)
    cols = write_types()
    write_types_be(cols)
    write_interleaved(x)
    write_reuse(x)
    write_daqmx()
    write_broken()
    (OUT / "SOURCE.txt").write_text(
        "Written by tests/data/rig/generate_tdms.py with nptdms %s (numpy %s).\n"
        "rig, mixed, rates and types.tdms: nptdms TdmsWriter.\n"
        "interleaved, reuse, types_be and daqmx.tdms: built byte by byte by the script (nptdms\n"
        "writes none of these layouts) and read back with nptdms TdmsFile, which returns\n"
        "exactly the twin's values.\n"
        "bad_magic and bad_length.tdms: byte surgery on types.tdms; truncated.tdms: rig.tdms cut.\n"
        % (nptdms.__version__, np.__version__))


if __name__ == "__main__":
    main()
