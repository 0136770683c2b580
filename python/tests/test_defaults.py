"""The default channels of a MATLAB file (written here by scipy.io.savemat) whose variables
differ in length: the largest set of one length and rate is analysed, the others are named
in ``left_out`` and ``warnings``, and an error that follows from the default choice says so."""

import numpy as np
import pytest
import scipy.io

import miso
from conftest import assert_same_frame, correlated


def _stray_file(path, rows=120_000, stray_rows=10_000):
    x = correlated(rows, channels=3, seed=11)
    stray = np.random.default_rng(3).standard_normal(stray_rows)
    scipy.io.savemat(
        path,
        {"fs": 1000.0, "a": x[:, :1], "stray": stray[:, None], "b": x[:, 1:2], "c": x[:, 2:]},
    )
    return x


def test_a_stray_variable_is_left_out_and_named(tmp_path):
    path = tmp_path / "stray.mat"
    x = _stray_file(path)
    result = miso.coherence(path)
    assert result.inputs == ["a", "b"] and result.output == "c"
    assert result.left_out == ["stray"]
    line = "left out of the default choice: stray (10000 samples, the others 120000)"
    assert sum(line in w for w in result.warnings) == 1, result.warnings
    # The same samples from memory: the same analysis, bit for bit.
    want = miso.coherence({"a": x[:, 0], "b": x[:, 1], "c": x[:, 2]}, fs=1000.0)
    assert_same_frame(result.to_pandas(), want.to_pandas())
    assert want.left_out == []
    # Named channels: no default, nothing left out.
    named = miso.coherence(path, inputs=["a", "b"], output="c")
    assert named.left_out == [] and not any("left out" in w for w in named.warnings)


def test_the_stray_variable_named_is_honoured_and_the_error_names_the_lengths(tmp_path):
    path = tmp_path / "stray.mat"
    _stray_file(path)
    with pytest.raises(miso.DataError) as error:
        miso.coherence(path, inputs=["a", "stray", "b"], output="c")
    message = str(error.value)
    assert "too few averages: 3 inputs need at least 4 segments, got 3" in message
    assert "the channels used differ in length: a 120000 samples, stray 10000" in message
    assert "default" not in message


def test_an_error_from_the_default_choice_names_it_in_keywords(tmp_path):
    path = tmp_path / "short.mat"
    _stray_file(path, rows=8000, stray_rows=1000)
    with pytest.raises(miso.DataError) as error:
        miso.coherence(path)
    message = str(error.value)
    assert message.startswith(f"{path}: with the default channels a, b, c (no inputs= given; ")
    assert "left out: stray (1000 samples, the others 8000)): too few averages" in message
    assert error.value.path == str(path)
