"""The exception classes: each failure is raised as the subclass of `miso.MisoError` for its
kind (never the base itself), with the file and the position as attributes, and options
named as keyword arguments; and the public API type-checks under `mypy --strict`."""

import os
import textwrap

import numpy as np
import pytest

import miso
from conftest import DATA

SMALL = DATA / "miso_small.csv"
POSITION = ("path", "line", "column", "offset", "channel", "sample", "option")


def raised(*args, **kwargs):
    with pytest.raises(miso.MisoError) as caught:
        miso.coherence(*args, **kwargs)
    error = caught.value
    assert type(error) is not miso.MisoError, error
    for name in POSITION:
        assert hasattr(error, name), name
    return error


def test_the_hierarchy():
    for name in ("FormatError", "ChannelError", "OptionError", "DataError", "InternalError",
                 "FileError"):
        cls = getattr(miso, name)
        assert issubclass(cls, miso.MisoError) and name in miso.__all__, name
    assert issubclass(miso.TruncatedError, miso.FormatError)
    assert issubclass(miso.FileError, OSError)
    assert issubclass(miso.MissingFileError, miso.FileError)
    assert issubclass(miso.MissingFileError, FileNotFoundError)
    assert miso.MisoError.__module__ == "miso" and miso.FileError.__module__ == "miso"


def test_a_missing_file_is_a_file_not_found_error(tmp_path):
    missing = tmp_path / "missing.csv"
    with pytest.raises(FileNotFoundError) as caught:
        miso.coherence(missing)
    error = caught.value
    assert isinstance(error, miso.MissingFileError)
    assert error.path == str(missing)
    assert str(error).startswith(f"{missing}: ")


def test_a_bad_cell_is_a_format_error_with_line_and_column(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n3,x\n")
    error = raised(bad, fs=1, nperseg=1)
    assert type(error) is miso.FormatError
    assert (error.path, error.line, error.column, error.channel) == (str(bad), 3, 2, "b")
    assert error.offset is None and error.sample is None and error.option is None


def test_a_truncated_recording_is_a_truncated_error():
    truncated = DATA / "rig" / "tdms" / "truncated.tdms"
    error = raised(truncated, nperseg=64)
    assert type(error) is miso.TruncatedError
    assert error.path == str(truncated) and isinstance(error.offset, int)
    assert str(error).endswith("(allow_truncated=True analyses them)")


def test_an_unknown_channel_is_a_channel_error():
    error = raised(SMALL, inputs=["nope"])
    assert type(error) is miso.ChannelError
    assert error.path == str(SMALL)
    assert "unknown column 'nope'" in str(error)


def test_options_are_named_as_keywords(tmp_path):
    raw = tmp_path / "x.f64"
    np.zeros(12).tofile(raw)
    cases = [
        (dict(data=raw), "format", "pass format='f32'|'f64', channels=N and fs=…"),
        (dict(data=raw, format="f64"), "channels", "need channels=N"),
        (dict(data=raw, format="f64", channels=2), "fs", "carry no sampling rate: pass fs=…"),
        (dict(data=raw, format="f64", channels=5, fs=1), "channels",
         "wrong channels or format?"),
        (dict(data=SMALL, names=["a", ""]), "names", "names: name 2 is empty"),
        (dict(data=SMALL, names=["a", "b"]), "names", "names gives 2 names but the file has"),
        (dict(data=DATA / "rig" / "tdms" / "rig.tdms", channels=2), "channels",
         "channels applies to WAV and raw input only"),
        (dict(data=SMALL, fs=-1), "fs", "fs must be a positive number of Hz, got -1"),
    ]
    for kwargs, option, words in cases:
        error = raised(**kwargs)
        assert type(error) is miso.OptionError, (kwargs, error)
        assert error.option == option, (kwargs, error.option)
        assert words in str(error), (kwargs, str(error))
        assert " --" not in str(error), str(error)


def test_python_side_checks_raise_a_subclass():
    with pytest.raises(miso.OptionError):
        miso.spectral_matrix(np.zeros(8), fs=1.0)
    with pytest.raises(miso.ChannelError):
        miso.coherence({"a": np.zeros(64), "b": np.zeros(64)}, fs=1, output="c", nperseg=8)
    with pytest.raises(miso.DataError):
        miso.coherence({"a": np.zeros(64), "b": ["x"] * 64}, fs=1, nperseg=8)


EXAMPLE = '''
    """A user's script: the public API, type-checked."""
    from typing import Optional

    import numpy as np

    import miso


    def rms_coherence(path: str) -> Optional[float]:
        try:
            result: miso.CoherenceResult = miso.coherence(path, nperseg=256, band="1:100")
        except miso.MissingFileError as error:
            print(error.path)
            return None
        except miso.FormatError as error:
            where: Optional[int] = error.line
            print(error.path, where, error.column, error.channel)
            return None
        except (miso.ChannelError, miso.OptionError) as error:
            option: Optional[str] = error.option
            print(option)
            return None
        f, g = miso.spectral_matrix(np.zeros((512, 2)), fs=100.0, nperseg=64)
        acc = miso.Accumulator(100.0, 2, nperseg=64)
        acc.push(np.zeros((512, 2)))
        copy: miso.Accumulator = miso.Accumulator.from_bytes(acc.to_bytes())
        copy.merge(acc)
        channels: int = copy.channels
        recording = miso.read(path)
        samples: int = recording.n_samples
        frf: miso.FrfResult = miso.frf(path, "road_m", ["response_m"], estimator="hv")
        frf.to_uff(path + ".uff", nodes={"response_m": (1, "+Z")})
        rpm = miso.tacho_rpm(np.sin(np.linspace(0.0, 60.0, 6000)), 1000.0, 1)
        table = miso.rpm_map(
            path, inputs=["x"], output="y", rpm="rpm_rpm", rpm_step=100.0, nperseg=256
        )
        cuts = miso.orders(path, columns="y", orders=[2.0, 4], tacho="tacho_v", pulses_per_rev=1)
        rows: int = len(table) + len(cuts)
        return float(np.sqrt(np.mean(result.multiple**2))) + channels + samples + len(rpm) + rows
'''


def test_the_public_api_type_checks_under_mypy_strict(tmp_path):
    import mypy.api  # a test requirement (.ci/run installs it): missing, this test fails

    script = tmp_path / "example.py"
    script.write_text(textwrap.dedent(EXAMPLE))
    stdout, stderr, status = mypy.api.run(
        ["--strict", "--no-incremental", "--cache-dir", os.devnull, str(script)]
    )
    assert status == 0, stdout + stderr
    # And the checker does check: a wrong type is reported.
    (tmp_path / "wrong.py").write_text(
        "import miso\n\nline: str = miso.FormatError('x').line\n"
    )
    stdout, _, status = mypy.api.run(
        ["--strict", "--no-incremental", "--cache-dir", os.devnull, str(tmp_path / "wrong.py")]
    )
    assert status == 1 and "Incompatible types" in stdout, stdout
