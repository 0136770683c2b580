#!/usr/bin/env python3
"""Write the seed corpus fuzz/corpus/<target>/ (standard library only).

The rig targets get small files from tests/data/rig/<format>/ as they are; the csv and raw
targets get a layout byte (see their fuzz targets) in front of the text or samples; WAV,
raw and options seeds are made here, since the repository has no such fixtures.

Run from anywhere: python3 fuzz/make_seeds.py. It replaces corpus/ whole.
"""

import math
import shutil
import struct
from pathlib import Path

FUZZ = Path(__file__).resolve().parent
ROOT = FUZZ.parent
DATA = ROOT / "tests" / "data"
CORPUS = FUZZ / "corpus"

RIG = {
    "tdms": [
        "types.tdms",
        "types_be.tdms",
        "daqmx.tdms",
        "reuse.tdms",
        "interleaved.tdms",
        "bad_length.tdms",
        "rates.tdms",
    ],
    "mdf4": [
        "small_uncompressed.mf4",
        "small_deflate.mf4",
        "linear.mf4",
        "rational.mf4",
        "nonuniform.mf4",
        "link_past_eof.mf4",
        "two_rates.mf4",
    ],
    "uff": [
        "bad_magic.uff",
        "nan_value.uff",
        "not_a_number.uff",
        "short_record.uff",
        "short_record_binary.uff",
        "truncated_ascii.uff",
        "truncated_binary.uff",
        "rig_mixed.uff",
    ],
    "mat": [
        "rig_single.mat",
        "rig_single_be.mat",
        "nan.mat",
        "bad_header.mat",
        "broken_zlib.mat",
        "size_past_end.mat",
        "truncated_v5.mat",
        "truncated_v5_compressed.mat",
        "truncated_v73.mat",
    ],
}


def lines(path, count):
    """The first `count` lines of a fixture."""
    with open(path, "rb") as f:
        return b"".join(f.readline() for _ in range(count))


def csv_seeds():
    # Layout byte: bits 0-1 delimiter, 2-3 skip rows, 4 header rows - 1, 5 trickle,
    # 6-7 comment (none, '#', '%', ';').
    seeds = {
        "miso_small_head": b"\x00" + lines(DATA / "miso_small.csv", 60),
        "miso_small_head_trickle": b"\x20" + lines(DATA / "miso_small.csv", 30),
        "scipy_comment": b"\x40" + (DATA / "miso_small_scipy.csv").read_bytes(),
        "scipy_skip": b"\x04" + lines(DATA / "spectra_small_scipy_options.csv", 40),
        "tdms_types": b"\x00" + lines(DATA / "rig" / "tdms" / "types.csv", 40),
        "uff_mixed": b"\x00" + lines(DATA / "rig" / "uff" / "rig_mixed.csv", 40),
        "semicolon_units": b"\x12"
        + b"time_s;force;accel\ns;N;m/s2\n0;1.5;-2\n0.001;1.25;-1.5\n0.002;1;-1\n0.003;0.5;0\n",
        "tab_comments": b"\x83"
        + b"% rig 7\nt\ta\tb\n0\t1\t2\n% pause\n0.5\t3\t4\n1.0\t5\t6\n\n1.5\t7\t8\n",
        "crlf_quoted": b"\x00"
        + b'"time","x y","z"\r\n0,"1.0",2e-3\r\n1,-1.0,+4\r\n2,nan,inf\r\n3,1e309,-0\r\n',
        "skip_title": b"\x48"
        + b"Test rig export\ncreated 2024-03-14\n# channels follow\nengine_n,road_m\n1,2\n3,4\n5,6\n",
        "semicolon_comment": b"\xc2" + b";; note\nt;v\n0;1\n1;2\n;; end\n2;3\n",
        "ambiguous": b"\x00" + b"a;b\tc\n1;2\t3\n",
        "one_column": b"\x00" + b"x\n1\n2\n3\n4\n",
        "ragged": b"\x00" + b"t,a,b\n0,1,2\n1,2\n2,3,4,5\n",
        "no_rows": b"\x00" + b"time_s,a\n",
        # The shapes read without options: pandas' index column, a trailing delimiter,
        # units under and in the header, a metadata block, decimal commas.
        "pandas_index": b"\x00"
        + b",time_s,a,b\n0,0,0.12345678901234568,-1.2345678901234567e-05\n"
        + b"1,0.001,2.5,3\n2,0.002,1,9007199254740993\n",
        "trailing_delimiter": b"\x00" + b"time_s,a,b,\r\n0,1,2,\r\n0.001,3,4,\r\n",
        "header_units": b"\x00" + b"Time [ms], x1 [m/s^2], x2 (N)\n0, 1.5, 2\n1, 2.5, 3\n2, 3.5, 4\n",
        "units_row": b"\x00" + b"time_s,a,b\ns,m/s2,N\n0,1,2\n0.5,3,4\n1,5,6\n",
        "metadata_decimal_comma": b"\x00"
        + b"# Sample rate: 1000 Hz\n# operator: x\na;b\n-0,0012;1,5\n2,25;3\n",
        "savetxt_header": b"\x00" + b"# time_s,a\n0,1.2345678901234567\n0.1,2\n",
        "ambiguous_decimal": b"\x00" + b"a;b\n1.234,5;2\n",
    }
    return seeds


def riff(fmt_chunk, data, extra=b""):
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt_chunk)) + fmt_chunk + extra
    body += b"data" + struct.pack("<I", len(data)) + data
    return b"RIFF" + struct.pack("<I", len(body)) + body


def pcm_fmt(tag, channels, rate, bits):
    block = channels * bits // 8
    return struct.pack("<HHIIHH", tag, channels, rate, rate * block, block, bits)


def tone(n, scale):
    return [scale * math.sin(0.05 * k) for k in range(n)]


def wav_seeds():
    i16_mono = b"".join(struct.pack("<h", int(v)) for v in tone(400, 30000))
    u8_stereo = b"".join(
        struct.pack("<BB", int(128 + v), int(128 - v)) for v in tone(300, 100)
    )
    i24 = b"".join(struct.pack("<i", int(v))[:3] for v in tone(200, 8_000_000))
    i32_three = b"".join(
        struct.pack("<iii", int(v), -int(v), 7) for v in tone(100, 2_000_000_000)
    )
    f32_two = b"".join(struct.pack("<ff", v, 2 * v) for v in tone(200, 0.9))
    f32_nan = struct.pack("<ffff", 0.1, float("nan"), 0.3, float("inf"))
    # WAVE_FORMAT_EXTENSIBLE, 16-bit PCM, 2 channels.
    ext = pcm_fmt(0xFFFE, 2, 8000, 16) + struct.pack("<HHI", 22, 16, 3)
    ext += bytes.fromhex("0100000000001000800000aa00389b71")
    i16_stereo = b"".join(struct.pack("<hh", int(v), int(-v)) for v in tone(200, 1000))
    return {
        "i16_mono": riff(pcm_fmt(1, 1, 48000, 16), i16_mono),
        "u8_stereo": riff(pcm_fmt(1, 2, 8000, 8), u8_stereo),
        "i24_mono": riff(pcm_fmt(1, 1, 44100, 24), i24),
        "i32_three": riff(pcm_fmt(1, 3, 1000, 32), i32_three),
        "f32_stereo": riff(pcm_fmt(3, 2, 2000, 32), f32_two),
        "f32_nonfinite": riff(pcm_fmt(3, 1, 100, 32), f32_nan),
        "extensible": riff(ext, i16_stereo),
        "list_chunk": riff(
            pcm_fmt(1, 1, 1000, 16), i16_mono[:200], b"LIST\x08\x00\x00\x00INFOabcd"
        ),
        "header_only": riff(pcm_fmt(1, 1, 1000, 16), b"")[:44],
        "cut_data": riff(pcm_fmt(1, 1, 1000, 16), i16_mono)[:101],
    }


def raw_seeds():
    # Layout byte: bit 0 f64, bits 1-7 channels.
    def f32(values):
        return b"".join(struct.pack("<f", v) for v in values)

    def f64(values):
        return b"".join(struct.pack("<d", v) for v in values)

    return {
        "f32_one": bytes([1 << 1]) + f32(tone(256, 1.0)),
        "f32_three": bytes([3 << 1]) + f32(tone(300, 2.0)),
        "f64_two": bytes([2 << 1 | 1]) + f64(tone(200, 5.0)),
        "f64_nan": bytes([1 << 1 | 1]) + f64([0.0, 1.0, float("nan"), 2.0]),
        "f32_inf": bytes([2 << 1]) + f32([1.0, float("inf"), 3.0, 4.0]),
        "f32_partial": bytes([2 << 1]) + f32([1.0, 2.0, 3.0]),
        "zero_channels": bytes([0]) + f32([1.0, 2.0]),
        "f64_many": bytes([127 << 1 | 1]) + f64(tone(127 * 2, 1.0)),
    }


def options_seeds():
    def size(value, width=2):
        tag = {1: 0, 2: 1, 4: 2, 8: 3}[width]
        return bytes([tag]) + value.to_bytes(width, "little")

    def seed(flags, more, fs, param, fraction, nperseg, noverlap, nfft, channels, n):
        head = bytes([flags, more]) + struct.pack("<ddd", fs, param, fraction)
        head += size(nperseg) + size(noverlap) + size(nfft) + size(channels, 1)
        samples = bytes(int(128 + 100 * math.sin(0.3 * k)) & 0xFF for k in range(n))
        return head + samples

    return {
        # hann, default overlap, one channel
        "hann_default": seed(0x10, 0, 1000.0, 0.0, 0.0, 64, 0, 0, 1, 512),
        # hamming, noverlap, nfft, linear detrend, spectrum scaling, two channels
        "hamming_nfft": seed(0x61, 0x05, 500.0, 0.0, 0.0, 50, 10, 64, 2, 800),
        # kaiser beta 8.6, symmetric, interleaved push, three channels
        "kaiser": seed(0x9E, 0x00, 2000.0, 8.6, 0.0, 32, 0, 0, 3, 600),
        # tukey alpha 0.25, fraction overlap 0.75, rate changed
        "tukey_fraction": seed(0x15, 0x12, 100.0, 0.25, 0.75, 40, 0, 0, 1, 400),
        # flattop, boxcar: too few samples for a segment
        "flattop_short": seed(0x14, 0, 1.0, 0.0, 0.0, 256, 0, 0, 2, 100),
        "boxcar_nan": seed(0x03, 0x08, 10.0, 0.0, 0.0, 16, 0, 0, 1, 64),
        # refused: overlap too large, nfft too short, bad fs, zero channels
        "overlap_too_large": seed(0x10, 0x01, 1000.0, 0.0, 0.0, 64, 64, 0, 1, 128),
        "nfft_short": seed(0x10, 0x04, 1000.0, 0.0, 0.0, 64, 0, 32, 1, 128),
        "fs_nan": seed(0x10, 0, float("nan"), 0.0, 0.0, 64, 0, 0, 1, 128),
        "no_channels": seed(0x10, 0, 1000.0, 0.0, 0.0, 64, 0, 0, 0, 128),
        "kaiser_beta_big": seed(0x06, 0, 1000.0, 1e6, 0.0, 8, 0, 0, 1, 64),
    }


def write(target, seeds):
    folder = CORPUS / target
    folder.mkdir(parents=True)
    for name, data in seeds.items():
        (folder / name).write_bytes(data)


def main():
    if CORPUS.exists():
        shutil.rmtree(CORPUS)
    write("csv", csv_seeds())
    write("wav", wav_seeds())
    write("raw", raw_seeds())
    write("options", options_seeds())
    for target, names in RIG.items():
        folder = DATA / "rig" / target
        if not folder.is_dir():
            print(f"no {folder.relative_to(ROOT)}: no {target} seeds")
            continue
        write(target, {name: (folder / name).read_bytes() for name in names})
    for folder in sorted(CORPUS.iterdir()):
        size = sum(f.stat().st_size for f in folder.iterdir())
        print(f"{folder.name}: {len(list(folder.iterdir()))} seeds, {size} bytes")


if __name__ == "__main__":
    main()
