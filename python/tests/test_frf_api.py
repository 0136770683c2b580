"""`miso.frf` against `spectral frf` on the same file (the same bits: one library writes
both), the in-memory route against the file route, the MIMO H1 against `numpy.linalg.solve`
on scipy's `csd` matrix, `to_uff` read back by pyuff; and `miso.tacho_rpm` against the
speed of a synthetic run-up."""

import numpy as np
import pandas as pd
import pytest

import miso
from conftest import assert_same_frame, read_csv
from test_frf import FS, NAMES, NPERSEG, assert_close, data_file, record, scipy_matrix  # noqa: F401


def test_frf_of_a_file_is_the_command_lines_csv(cli, data_file):
    path, _ = data_file
    out = cli.tmp_path / "frf.csv"
    run = cli.run("frf", path, "--nperseg", NPERSEG, "--inputs", "x1,x2",
                  "--outputs", "y1,y2", "-o", out)
    assert run.returncode == 0, run.stderr
    want = read_csv(out)
    result = miso.frf(path, ["x1", "x2"], ["y1", "y2"], nperseg=NPERSEG)
    got = pd.DataFrame(dict(result.columns()))
    assert_same_frame(got, want)
    frame = result.to_pandas()
    assert "y1/x2" in frame.columns and "y1/x2_re" not in frame.columns
    assert frame["y1/x2"].dtype == np.complex128
    np.testing.assert_array_equal(frame["y1/x2"].to_numpy().imag, want["y1/x2_im"].to_numpy())
    assert list(frame.columns)[-2:] == ["coherence_y1", "coherence_y2"]


def test_frf_in_memory_equals_the_file_and_numpy_solve(data_file):
    path, x = data_file
    frame = pd.DataFrame(x, columns=NAMES)
    from_memory = miso.frf(frame, ["x1", "x2"], "y1", fs=FS, nperseg=NPERSEG)
    from_file = miso.frf(path, ["x1", "x2"], "y1", nperseg=NPERSEG)
    for key in from_file.h:
        np.testing.assert_array_equal(from_memory.h[key], from_file.h[key])
    _, g = scipy_matrix(x[:, [0, 1, 2]])
    want = np.linalg.solve(g[:, :2, :2], g[:, :2, 2:3])[:, :, 0]
    assert_close(from_memory.h[("y1", "x1")], want[:, 0])
    assert_close(from_memory.h[("y1", "x2")], want[:, 1])
    assert from_memory.estimator == "h1" and from_memory.segments > 100


@pytest.mark.parametrize("binary", [False, True])
def test_to_uff_is_read_back_by_pyuff(tmp_path, data_file, binary):
    import pyuff

    path, _ = data_file
    result = miso.frf(path, "x1", ["y1", "y2"], estimator="hv", nperseg=NPERSEG)
    out = tmp_path / "frf.uff"
    result.to_uff(out, binary=binary, with_coherence=True, nodes={"y1": (12, "+Z"), "x1": (3, -1)})
    # 58 writes 13 significant digits (E20.12), 58b the doubles themselves.
    rtol = 0 if binary else 5e-12
    sets = pyuff.UFF(str(out)).read_sets()
    assert [s["func_type"] for s in sets] == [4, 4, 6, 6]
    first = sets[0]
    assert (first["rsp_node"], first["rsp_dir"], first["ref_node"], first["ref_dir"]) == (12, 3, 3, -1)
    np.testing.assert_allclose(first["data"], result.h[("y1", "x1")], rtol=rtol, atol=0)
    np.testing.assert_allclose(sets[3]["data"], result.coherence["y2"], rtol=rtol, atol=0)


def test_frf_refuses_bad_requests_as_miso_errors(data_file):
    path, _ = data_file
    with pytest.raises(miso.OptionError, match="estimator"):
        miso.frf(path, "x1", "y1", estimator="h3")
    with pytest.raises(miso.ChannelError):
        miso.frf(path, "nope", "y1")
    result = miso.frf(path, "x1", "y1", nperseg=NPERSEG)
    with pytest.raises(miso.OptionError, match="direction"):
        result.to_uff("unused.uff", nodes={"y1": (1, "W")})
    with pytest.raises(miso.OptionError, match="not among"):
        result.to_uff("unused.uff", nodes={"z": (1, 1)})


def test_tacho_rpm_follows_a_linear_run_up():
    fs, seconds, rpm0, rpm1 = 5000.0, 4.0, 800.0, 2400.0
    t = np.arange(int(fs * seconds)) / fs
    revolutions = (rpm0 * t + (rpm1 - rpm0) * t**2 / (2 * seconds)) / 60.0
    # A sine through one period per revolution: rising through 0 at every whole turn.
    tacho = np.sin(2 * np.pi * revolutions)
    rpm = miso.tacho_rpm(tacho, fs, 1)
    truth = rpm0 + (rpm1 - rpm0) * t / seconds
    # Held before the first and after the last pulse-pair midpoint: away from both ends.
    settled = (revolutions > 2.0) & (revolutions < revolutions[-1] - 2.0)
    assert np.max(np.abs(rpm[settled] - truth[settled]) / truth[settled]) < 1e-3


def test_tacho_rpm_refuses_a_constant_tacho_and_bad_arguments():
    with pytest.raises(miso.DataError, match="constant"):
        miso.tacho_rpm(np.ones(1000), 1000.0, 1)
    with pytest.raises(miso.OptionError, match="pulses_per_rev"):
        miso.tacho_rpm(np.ones(1000), 1000.0, 0)
    with pytest.raises(miso.OptionError, match="fs"):
        miso.tacho_rpm(np.ones(1000), -1.0, 1)


def test_non_finite_samples_refused_or_their_segments_dropped():
    rng = np.random.default_rng(5)
    x = rng.standard_normal((4000, 3))
    x[:, 2] += x[:, 0]
    x[1000, 1] = np.nan
    frame = pd.DataFrame(x, columns=["a", "b", "y"])
    with pytest.raises(miso.DataError, match="row 1000"):
        miso.coherence(frame, fs=100.0, nperseg=64)
    kept = miso.coherence(frame, fs=100.0, nperseg=64, non_finite="drop-segments")
    # Segments of 64 at step 32 starting at 960 and 992 hold row 1000.
    assert kept.segments == (4000 - 64) // 32 + 1 - 2
    assert any("2 Welch segments left out" in w for w in kept.warnings), kept.warnings
    with pytest.raises(miso.OptionError, match="non_finite"):
        miso.coherence(frame, fs=100.0, nperseg=64, non_finite="skip")


def test_to_pandas_keys_the_frfs_by_their_channels_not_by_their_names():
    rng = np.random.default_rng(9)
    x = rng.standard_normal(4096)
    data = {"in/a": x, "out_re": 0.5 * x + 0.1 * rng.standard_normal(4096)}
    result = miso.frf(data, "in/a", "out_re", fs=100.0, nperseg=256)
    frame = result.to_pandas()
    assert list(frame.columns)[:2] == ["frequency_hz", "out_re/in/a"]
    np.testing.assert_array_equal(frame["out_re/in/a"].to_numpy(), result.h[("out_re", "in/a")])
    assert "coherence_out_re" in frame.columns
