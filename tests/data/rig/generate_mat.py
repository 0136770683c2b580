#!/usr/bin/env python3
"""MATLAB .mat fixtures: level-5 files by scipy.io.savemat, v7.3 (HDF5) files by h5py.

Run from the repository root: `python tests/data/rig/generate_mat.py`. Writes into
tests/data/rig/mat/:

- rig_v5.mat: savemat format '5', uncompressed: `fs` = 1000.0, then the five channels of
  common.py as separate vectors named NAMES (engine_n and road_m as n×1 columns, the others
  as 1×n rows), a char variable `comment` and a cell `notes` (not channels). Twin: rig.csv.
- rig_v5_compressed.mat: the same with do_compression=True (each variable one
  miCOMPRESSED element), plus a complex `z` and a struct `meta` (not channels). Twin: rig.csv.
- rig_matrix.mat: `fs` and the matrix X (4096×5, samples in rows), uncompressed: channels
  X_1..X_5. Twin: rig_matrix.csv.
- rig_matrix_rows.mat: `fs` and X stored transposed (5×4096, samples along the rows),
  compressed: again channels X_1..X_5. Twin: rig_matrix.csv.
- rig_single.mat: `Fs` and engine_n as single precision, road_m as int16 counts
  (round(road_m * 1000)). Twin: rig_single.csv with the decoded f64 values.
- rig_v73.mat: HDF5 with the 512-byte user block whose first 128 bytes are the MATLAB 7.3
  header, root datasets carrying MATLAB_class, column-major as MATLAB writes them (an n×1
  vector is an HDF5 dataset of shape (1, n)): `fs`, engine_n and road_m contiguous,
  roll_rad chunked with deflate, torque_nm chunked with shuffle and deflate, response_m
  chunked (uncompressed, big-endian), and a char `comment` (uint16, not a channel). Twin: rig.csv.
- rig_v73_matrix.mat: HDF5 X (MATLAB 4096×5, HDF5 shape (5, 4096)) chunked (2, 1000) with
  deflate, so edge chunks are partial in both directions. Twin: rig_matrix.csv.

- rig_single_be.mat: rig_single.mat rewritten big-endian (endian indicator 'MI', every tag
  and value byte-swapped). Twin: rig_single.csv.

Corrupt fixtures, by byte surgery on small files of the same layout as rig_v5*.mat and
rig_v73.mat (the first 256 samples of each channel, all as n×1 columns):
- bad_header.mat: a level-5 file whose header text says "MATLAB 4.0".
- truncated_v5.mat: cut 100 samples (and 3 bytes) into roll_rad's data.
- truncated_v5_compressed.mat: a compressed file cut halfway into roll_rad's stream.
- broken_zlib.mat: a compressed file with 64 bytes in the middle of road_m's stream
  overwritten.
- size_past_end.mat: road_m's element claims 0x7ffffff0 bytes.
- nan.mat: one vector `x` (n = 100) whose sample 17 is NaN.
- truncated_v73.mat: a v7.3 file (fs, engine_n, road_m, contiguous) cut 100 samples (and 5
  bytes) into road_m's data, the last in the file.
"""
import pathlib
import struct
import sys

import h5py
import numpy as np
import scipy
import scipy.io

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from common import FS, N, NAMES, signals, write_csv  # noqa: E402

OUT = pathlib.Path("tests/data/rig/mat")
SMALL = 256


def v5_elements(data):
    """(name, tag offset, nbytes, type) of each top-level element of a level-5 file."""
    out = []
    pos = 128
    while pos + 8 <= len(data):
        mtype, nbytes = struct.unpack_from("<II", data, pos)
        name = None
        if mtype == 14:
            # flags (16 bytes), dims (8 + padded), name.
            p = pos + 8 + 16
            _, dbytes = struct.unpack_from("<II", data, p)
            p += 8 + ((dbytes + 7) // 8) * 8
            ntype, nlen = struct.unpack_from("<II", data, p)
            if ntype >> 16:
                name = data[p + 4 : p + 4 + (ntype >> 16)].decode()
            else:
                name = data[p + 8 : p + 8 + nlen].decode()
        out.append((name, pos, nbytes, mtype))
        pos += 8 + nbytes
    return out


def v5_data_offset(data, tag):
    """Offset of the real part's values of the uncompressed miMATRIX at `tag`."""
    p = tag + 8 + 16
    _, dbytes = struct.unpack_from("<II", data, p)
    p += 8 + ((dbytes + 7) // 8) * 8
    ntype, nlen = struct.unpack_from("<II", data, p)
    p += 8 if ntype >> 16 else 8 + ((nlen + 7) // 8) * 8
    return p + 8


MI_SIZE = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8}


def to_big_endian(data):
    """An uncompressed level-5 file of numeric arrays, byte-swapped to big-endian."""
    out = bytearray(data[:128])
    out[126:128] = b"MI"
    struct.pack_into(">H", out, 124, struct.unpack_from("<H", data, 124)[0])

    def element(pos, end):
        """Swap the sub-elements in data[pos:end] into out."""
        while pos < end:
            w0, w1 = struct.unpack_from("<II", data, pos)
            if w0 >> 16:
                mtype, nbytes, body, stride = w0 & 0xFFFF, w0 >> 16, pos + 4, 8
                out.extend(struct.pack(">I", w0))
            else:
                mtype, nbytes, body = w0, w1, pos + 8
                stride = 8 + ((nbytes + 7) // 8) * 8
                out.extend(struct.pack(">II", w0, w1))
            size = MI_SIZE[mtype]
            raw = data[body : body + nbytes]
            for k in range(0, nbytes, size):
                out.extend(raw[k : k + size][::-1])
            out.extend(b"\0" * ((stride - (body - pos) - nbytes)))
            pos += stride

    pos = 128
    while pos < len(data):
        mtype, nbytes = struct.unpack_from("<II", data, pos)
        assert mtype == 14
        out.extend(struct.pack(">II", mtype, nbytes))
        element(pos + 8, pos + 8 + nbytes)
        pos += 8 + nbytes
    assert len(out) == len(data)
    return bytes(out)


def mat73_header():
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  5 10:00:00 2026 HDF5 schema 1.00 ."
    head = text.ljust(116, b" ") + b"\0" * 8 + struct.pack("<H", 0x0200) + b"IM"
    assert len(head) == 128
    return head.ljust(512, b"\0")


def write_v73(path, fill):
    with h5py.File(path, "w", userblock_size=512, libver="earliest") as f:
        fill(f)
    with open(path, "r+b") as fh:
        fh.write(mat73_header())


def matlab_attr(ds, cls):
    ds.attrs.create("MATLAB_class", np.bytes_(cls))


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    _, x = signals()
    cols = [x[:, k].copy() for k in range(5)]
    write_csv(OUT / "rig.csv", NAMES, cols)
    write_csv(OUT / "rig_matrix.csv", [f"X_{k + 1}" for k in range(5)], cols)

    # Level 5: separate vectors, both orientations.
    v = {"fs": np.array([[FS]])}
    for k, name in enumerate(NAMES):
        v[name] = cols[k].reshape(-1, 1) if k < 2 else cols[k].reshape(1, -1)
    plain = dict(v)
    plain["comment"] = "rig run 7, front axle"
    plain["notes"] = np.array([["a", np.array([1.0, 2.0])]], dtype=object)
    scipy.io.savemat(OUT / "rig_v5.mat", plain, format="5", do_compression=False)
    packed = dict(v)
    packed["z"] = np.array([1 + 2j, 3 - 1j])
    packed["meta"] = {"operator": "lab", "run": 7.0}
    scipy.io.savemat(OUT / "rig_v5_compressed.mat", packed, format="5", do_compression=True)

    # Matrices.
    scipy.io.savemat(OUT / "rig_matrix.mat", {"fs": np.array([[FS]]), "X": x},
                     format="5", do_compression=False)
    scipy.io.savemat(OUT / "rig_matrix_rows.mat", {"fs": np.array([[FS]]), "X": x.T.copy()},
                     format="5", do_compression=True)

    # Single precision and integers.
    single = cols[0].astype(np.float32)
    counts = np.round(cols[1] * 1000).astype(np.int16)
    scipy.io.savemat(OUT / "rig_single.mat",
                     {"Fs": np.array([[FS]]), "engine_n": single.reshape(-1, 1),
                      "road_m": counts.reshape(-1, 1)},
                     format="5", do_compression=False)
    write_csv(OUT / "rig_single.csv", ["engine_n", "road_m"],
              [single.astype(np.float64), counts.astype(np.float64)])

    (OUT / "rig_single_be.mat").write_bytes(
        to_big_endian((OUT / "rig_single.mat").read_bytes()))

    # v7.3 (HDF5, MATLAB's column-major layout: an n×1 vector is HDF5 shape (1, n)).
    def fill_vectors(f):
        ds = f.create_dataset("fs", data=np.array([[FS]]))
        matlab_attr(ds, "double")
        for k, name in enumerate(NAMES):
            data = cols[k].reshape(1, -1)
            if k < 2:
                ds = f.create_dataset(name, data=data)
            elif k == 2:
                ds = f.create_dataset(name, data=data, chunks=(1, 1024), compression="gzip")
            elif k == 3:
                ds = f.create_dataset(name, data=data, chunks=(1, 1500), compression="gzip",
                                      shuffle=True)
            else:
                ds = f.create_dataset(name, data=data.astype(">f8"), chunks=(1, 700))
            matlab_attr(ds, "double")
        text = np.frombuffer("rig run 7".encode("utf-16-le"), dtype="<u2").reshape(-1, 1)
        ds = f.create_dataset("comment", data=text)
        matlab_attr(ds, "char")
        ds.attrs.create("MATLAB_int_decode", np.int32(2))

    write_v73(OUT / "rig_v73.mat", fill_vectors)

    def fill_matrix(f):
        ds = f.create_dataset("fs", data=np.array([[FS]]))
        matlab_attr(ds, "double")
        ds = f.create_dataset("X", data=x.T.copy(), chunks=(2, 1000), compression="gzip")
        matlab_attr(ds, "double")

    write_v73(OUT / "rig_v73_matrix.mat", fill_matrix)

    # Corrupt fixtures, cut from small files of the same layout (the first 256 samples), so
    # that they stay small.
    small = {"fs": np.array([[FS]])}
    for k, name in enumerate(NAMES):
        small[name] = cols[k][:SMALL].reshape(-1, 1)
    scipy.io.savemat(OUT / "small_v5.mat", small, format="5", do_compression=False)
    scipy.io.savemat(OUT / "small_v5_compressed.mat", small, format="5", do_compression=True)
    good = (OUT / "small_v5.mat").read_bytes()
    (OUT / "small_v5.mat").unlink()
    bad = bytearray(good)
    bad[0:19] = b"MATLAB 4.0 MAT-file"
    (OUT / "bad_header.mat").write_bytes(bytes(bad))

    elems = {e[0]: e for e in v5_elements(good)}
    roll = v5_data_offset(good, elems["roll_rad"][1])
    (OUT / "truncated_v5.mat").write_bytes(good[: roll + 100 * 8 + 3])

    bad = bytearray(good)
    struct.pack_into("<I", bad, elems["road_m"][1] + 4, 0x7FFFFFF0)
    (OUT / "size_past_end.mat").write_bytes(bytes(bad))

    packed_bytes = (OUT / "small_v5_compressed.mat").read_bytes()
    (OUT / "small_v5_compressed.mat").unlink()
    celems = v5_elements(packed_bytes)
    # Compressed elements carry no name outside the stream: they come in dict order.
    order = list(small.keys())
    by_name = {order[i]: celems[i] for i in range(len(order))}
    _, tag, nbytes, mtype = by_name["roll_rad"]
    assert mtype == 15
    (OUT / "truncated_v5_compressed.mat").write_bytes(packed_bytes[: tag + 8 + nbytes // 2])
    _, tag, nbytes, _ = by_name["road_m"]
    bad = bytearray(packed_bytes)
    mid = tag + 8 + nbytes // 2
    bad[mid : mid + 64] = b"\xff" * 64
    (OUT / "broken_zlib.mat").write_bytes(bytes(bad))

    nan = np.linspace(0.0, 1.0, 100)
    nan[17] = np.nan
    scipy.io.savemat(OUT / "nan.mat", {"x": nan.reshape(-1, 1)}, format="5",
                     do_compression=False)

    def fill_small(f):
        ds = f.create_dataset("fs", data=np.array([[FS]]))
        matlab_attr(ds, "double")
        for name in NAMES[:2]:
            ds = f.create_dataset(name, data=small[name].reshape(1, -1))
            matlab_attr(ds, "double")

    write_v73(OUT / "small_v73.mat", fill_small)
    h5 = (OUT / "small_v73.mat").read_bytes()
    with h5py.File(OUT / "small_v73.mat", "r") as f:
        start = f[NAMES[1]].id.get_offset()
    (OUT / "small_v73.mat").unlink()
    assert start + SMALL * 8 == len(h5), "the last dataset's data should end the file"
    (OUT / "truncated_v73.mat").write_bytes(h5[: start + 100 * 8 + 5])

    (OUT / "SOURCE.txt").write_text(
        "Written by tests/data/rig/generate_mat.py (samples from tests/data/rig/common.py).\n"
        f"Level-5 files: scipy.io.savemat, scipy {scipy.__version__} (numpy {np.__version__}).\n"
        f"v7.3 files: h5py {h5py.__version__} (HDF5 {h5py.version.hdf5_version}), with the\n"
        "512-byte user block and MATLAB_class attributes as MATLAB writes them.\n"
        "Corrupt files: byte surgery on the good files, by the same script.\n"
    )


if __name__ == "__main__":
    main()
