"""In-memory data: DataFrame, dict, array and Recording give one analysis, and the file's."""

import numpy as np
import pandas as pd
import pytest

import miso
from conftest import DATA, assert_same_bits, assert_same_frame, correlated, read_csv

SMALL = DATA / "miso_small.csv"


def test_dataframe_dict_array_agree():
    x = correlated(8192, channels=4)
    names = ["a", "b", "c", "y"]
    frame = pd.DataFrame(x, columns=names)
    from_frame = miso.coherence(frame, fs=1000.0, nperseg=512)
    from_dict = miso.coherence({n: x[:, i] for i, n in enumerate(names)}, fs=1000.0, nperseg=512)
    from_array = miso.coherence(x, fs=1000.0, nperseg=512, names=names)
    from_fortran = miso.coherence(np.asfortranarray(x), fs=1000.0, nperseg=512, names=names)
    want = from_frame.to_pandas()
    for result in (from_dict, from_array, from_fortran):
        assert_same_frame(result.to_pandas(), want)
    assert from_frame.inputs == ["a", "b", "c"] and from_frame.output == "y"
    default_names = miso.coherence(x, fs=1000.0, nperseg=512)
    assert default_names.inputs == ["ch1", "ch2", "ch3"]


def test_a_c_ordered_array_with_non_finite_samples_is_its_columns():
    # A C-ordered array is read in place; with a NaN its error, and under
    # non_finite="drop-segments" its result, are those of the same samples as columns.
    x = correlated(6000, channels=3, seed=11)
    x[2500, 1] = np.nan
    names = ["a", "b", "y"]
    columns = {n: x[:, i].copy() for i, n in enumerate(names)}
    messages = []
    for data in (x, columns):
        with pytest.raises(miso.DataError, match="row 2500") as refused:
            miso.coherence(data, fs=100.0, nperseg=256, names=names)
        messages.append(str(refused.value))
    assert messages[0].startswith("<array>: ") and messages[1].startswith("<dict>: ")
    assert messages[0].removeprefix("<array>") == messages[1].removeprefix("<dict>")
    options = dict(fs=100.0, nperseg=256, non_finite="drop-segments")
    from_array = miso.coherence(x, names=names, **options)
    from_columns = miso.coherence(columns, **options)
    assert from_array.segments == from_columns.segments < (6000 - 256) // 128 + 1
    assert_same_frame(from_array.to_pandas(), from_columns.to_pandas())


def test_a_time_column_gives_fs_as_in_a_csv_file():
    frame = read_csv(SMALL)
    got = miso.coherence(frame, nperseg=256)
    want = miso.coherence(SMALL, nperseg=256)
    assert got.fs == want.fs == 500.0
    assert_same_frame(got.to_pandas(), want.to_pandas())
    # The same with explicit columns, and from a dict with the time column.
    by_name = miso.coherence(
        {c: frame[c].to_numpy() for c in frame.columns}, inputs=["road_m"], output="response_m",
        nperseg=256,
    )
    want = miso.coherence(SMALL, inputs=["road_m"], output="response_m", nperseg=256)
    assert_same_frame(by_name.to_pandas(), want.to_pandas())


def test_recording_round_trip():
    recording = miso.read(SMALL)
    assert recording.names == ["engine_n", "road_m", "response_m"]
    assert recording.time_name == "time_s" and recording.fs == 500.0
    assert recording.units == ["", "", ""]
    x = recording.to_numpy()
    assert x.shape == (3000, 3)
    frame = recording.to_pandas()
    assert list(frame.columns) == ["time_s", "engine_n", "road_m", "response_m"]
    want = miso.coherence(SMALL, nperseg=256).to_pandas()
    assert_same_frame(miso.coherence(recording, nperseg=256).to_pandas(), want)
    assert_same_frame(miso.coherence(frame, nperseg=256).to_pandas(), want)
    assert_same_frame(
        miso.coherence(x, fs=recording.fs, nperseg=256, names=recording.names).to_pandas(), want
    )


def test_read_a_rig_file_with_units():
    recording = miso.read(DATA / "rig" / "tdms" / "rig.tdms")
    assert "response_m" in recording.names
    assert len(recording.units) == len(recording.names)
    # The units nptdms wrote (tests/data/rig/common.py's UNITS), from the one open.
    assert recording.units == ["N", "m", "rad", "N m", "m"]
    assert recording.fs > 0
    twin = read_csv(DATA / "rig" / "tdms" / "rig.csv")
    for name in recording.names:
        assert_same_bits(recording.column(name), twin[name].to_numpy(), name)


def test_in_memory_errors():
    x = correlated(4096, channels=3)
    with pytest.raises(miso.OptionError, match=r"^<array>: no time column .*: pass fs=…$"):
        miso.coherence(x, nperseg=256)
    with pytest.raises(miso.MisoError, match=r"^<array>: unknown column 'z' \(columns: ch1, ch2, ch3\)$"):
        miso.coherence(x, fs=1, output="z", nperseg=256)
    bad = x.copy()
    bad[100, 1] = np.nan
    with pytest.raises(miso.MisoError, match=r"^<array>: column 'ch2', row 100: value NaN is not finite"):
        miso.coherence(bad, fs=1, nperseg=256)
    frame = pd.DataFrame({"time_s": np.r_[np.arange(100) / 10, 10.5 + np.arange(100) / 10],
                          "a": np.zeros(200), "b": np.zeros(200)})
    with pytest.raises(miso.MisoError, match=r"^<DataFrame>:100:1 \(column 'time_s'\): time step"):
        miso.coherence(frame, nperseg=16)
    with pytest.raises(miso.MisoError, match="disagrees with the time column 'time_s'"):
        miso.coherence(pd.read_csv(SMALL), fs=400, nperseg=256)
    with pytest.raises(miso.MisoError, match="not enough samples: one segment needs 8192, got 4096"):
        miso.coherence(x, fs=1, nperseg=8192)
    with pytest.raises(miso.MisoError, match="2 inputs need at least 3 segments"):
        miso.coherence(x[:300], fs=1, nperseg=256)
    with pytest.raises(miso.MisoError, match="names gives 2 names but the array has 3 columns"):
        miso.coherence(x, fs=1, names=["a", "b"])
    with pytest.raises(TypeError):
        miso.coherence(x, fs=1, format="csv")
