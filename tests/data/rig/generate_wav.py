#!/usr/bin/env python3
"""Write the WAV fixtures in tests/data/rig/wav/ with scipy and soundfile (run from the repo root).

Each file holds 3 channels of 300 frames at 8000 Hz (the first 300 samples of three rig
channels, scaled into [-1, 1) where the type needs it). Beside each, its twin `<name>.csv`
holds the values the writer's own reader gives back (`scipy.io.wavfile.read` for scipy's
files, `soundfile.read(dtype="float64")` for soundfile's; scipy's integer files are scaled
to float as soundfile does, `x / 2**(bits - 1)`), so the reader must match them exactly.

- scipy_f64.wav: scipy.io.wavfile.write of a float64 array (format tag 3, 64 bits).
- scipy_f32.wav: of a float32 array (format tag 3, 32 bits).
- scipy_i16.wav: of an int16 array (format tag 1).
- sf_f64.wav, sf_i16.wav, sf_i32.wav: soundfile.write (format WAV) with subtype DOUBLE,
  PCM_16, PCM_32.
- sf_f64_ext.wav, sf_f32_ext.wav, sf_i24_ext.wav: soundfile.write with format WAVEX
  (WAVE_FORMAT_EXTENSIBLE: format tag 0xFFFE and the float or PCM sub-format GUID), subtype
  DOUBLE, FLOAT, PCM_24.
"""
import pathlib
import sys

import numpy as np
import scipy
import scipy.io.wavfile
import soundfile

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import common  # noqa: E402

OUT = pathlib.Path(__file__).parent / "wav"
FS = 8000
FRAMES = 300


def write_twin(path, columns):
    common.write_csv(path, ["ch1", "ch2", "ch3"], [columns[:, k] for k in range(3)], fs=FS)


def main():
    OUT.mkdir(exist_ok=True)
    _, x = common.signals()
    x = x[:FRAMES, :3]
    x = 0.9 * x / np.max(np.abs(x))
    for name, data in [
        ("scipy_f64", x.astype(np.float64)),
        ("scipy_f32", x.astype(np.float32)),
        ("scipy_i16", np.round(x * 32767).astype(np.int16)),
    ]:
        path = OUT / f"{name}.wav"
        scipy.io.wavfile.write(path, FS, data)
        rate, back = scipy.io.wavfile.read(path)
        assert rate == FS
        if back.dtype == np.int16:
            back = back.astype(np.float64) / 32768.0
        write_twin(OUT / f"{name}.csv", back.astype(np.float64))
    for name, form, subtype in [
        ("sf_f64", "WAV", "DOUBLE"),
        ("sf_i16", "WAV", "PCM_16"),
        ("sf_i32", "WAV", "PCM_32"),
        ("sf_f64_ext", "WAVEX", "DOUBLE"),
        ("sf_f32_ext", "WAVEX", "FLOAT"),
        ("sf_i24_ext", "WAVEX", "PCM_24"),
    ]:
        path = OUT / f"{name}.wav"
        soundfile.write(path, x, FS, subtype=subtype, format=form)
        back, rate = soundfile.read(path, dtype="float64", always_2d=True)
        assert rate == FS
        write_twin(OUT / f"{name}.csv", back)
    (OUT / "SOURCE.txt").write_text(
        f"Written by tests/data/rig/generate_wav.py with scipy {scipy.__version__}, "
        f"soundfile {soundfile.__version__} (libsndfile {soundfile.__libsndfile_version__}), "
        f"numpy {np.__version__}.\n"
    )


if __name__ == "__main__":
    main()
