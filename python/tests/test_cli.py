"""`miso.coherence(path)` against the `spectral` binary on the same file: the same table,
bit for bit, and the same one-line messages for bad input."""

import numpy as np
import pytest

import miso
from conftest import DATA, assert_same_frame, correlated

SMALL = DATA / "miso_small.csv"
TDMS = DATA / "rig" / "tdms" / "rig.tdms"
RIG = ["--inputs", "engine_n,road_m,roll_rad,torque_nm", "--output", "response_m"]


def test_csv_with_a_time_column(cli):
    want = cli.coherence(SMALL, "--nperseg", "256")
    got = miso.coherence(SMALL, nperseg=256)
    assert got.inputs == ["engine_n", "road_m"] and got.output == "response_m"
    assert_same_frame(got.to_pandas(), want)


def test_csv_with_welch_options(cli):
    want = cli.coherence(
        SMALL, "--nperseg", "300", "--noverlap", "101", "--nfft", "512", "--window",
        "tukey:0.3", "--detrend", "linear", "--scaling", "spectrum", "--level", "0.9",
        "--inputs", "road_m,engine_n",
    )
    got = miso.coherence(
        str(SMALL), nperseg=300, noverlap=101, nfft=512, window=("tukey", 0.3),
        detrend="linear", scaling="spectrum", level=0.9, inputs=["road_m", "engine_n"],
    )
    assert_same_frame(got.to_pandas(), want)


def test_overlap_fraction_and_symmetric_window(cli):
    want = cli.coherence(
        SMALL, "--nperseg", "200", "--overlap", "0.3", "--window", "kaiser:6",
        "--symmetric-window", "--fs", "500",
    )
    got = miso.coherence(
        SMALL, nperseg=200, overlap=0.3, window=("kaiser", 6), symmetric_window=True, fs=500
    )
    assert_same_frame(got.to_pandas(), want)


def test_tdms_rig_recording(cli):
    want = cli.coherence(TDMS, "--nperseg", "512", *RIG)
    got = miso.coherence(
        TDMS, nperseg=512, inputs=["engine_n", "road_m", "roll_rad", "torque_nm"],
        output="response_m",
    )
    assert_same_frame(got.to_pandas(), want)


def test_raw_f64_with_format_options(cli, tmp_path):
    x = correlated(20000, channels=4, seed=3)
    path = tmp_path / "rig.f64"
    x.astype("<f8").tofile(path)
    want = cli.coherence(
        path, "--format", "f64", "--channels", "4", "--fs", "2048", "--nperseg", "1024",
        "--names", "a,b,c,y", "--output", "y", "--inputs", "c,a,b",
    )
    got = miso.coherence(
        path, format="f64", channels=4, fs=2048, nperseg=1024, names=["a", "b", "c", "y"],
        output="y", inputs=["c", "a", "b"],
    )
    assert_same_frame(got.to_pandas(), want)
    # Integer keys are 0-based positions.
    by_index = miso.coherence(
        path, format="f64", channels=4, fs=2048, nperseg=1024, names="a,b,c,y",
        output=3, inputs=[2, 0, 1],
    )
    assert_same_frame(by_index.to_pandas(), want)


def test_the_result_holds_the_table_columns(cli):
    got = miso.coherence(SMALL, nperseg=256, level=0.99)
    frame = got.to_pandas()
    np.testing.assert_array_equal(frame["frequency_hz"], got.frequency_hz)
    np.testing.assert_array_equal(frame["partial_road_m"], got.partial["road_m"])
    np.testing.assert_array_equal(frame["multiple_hi"], got.multiple_hi)
    np.testing.assert_array_equal(frame["significance_engine_n"], got.significance["engine_n"])
    np.testing.assert_array_equal(frame["frf_road_m_im"], got.frf["road_m"].imag)
    np.testing.assert_array_equal(frame["averages"], got.averages_per_bin)
    assert got.fs == 500.0 and got.level == 0.99 and got.segments == 22
    summary = got.summary()
    assert list(summary.index) == ["engine_n", "road_m", "multiple"]
    assert summary.loc["road_m", "bins"] == len(got.frequency_hz) - 1
    narrow = got.summary(band="10:20")
    assert narrow.loc["road_m", "bins"] == np.count_nonzero(
        (got.frequency_hz >= 10) & (got.frequency_hz <= 20)
    )


def cli_message(cli, *args):
    return cli.error("coherence", *args)


def miso_message(*args, **kwargs):
    with pytest.raises(miso.MisoError) as caught:
        miso.coherence(*args, **kwargs)
    return str(caught.value)


@pytest.mark.parametrize(
    "cli_args,kwargs",
    [
        (["--nperseg", "0"], dict(nperseg=0)),
        (["--nperseg", "64", "--noverlap", "64"], dict(nperseg=64, noverlap=64)),
        (["--nperseg", "64", "--nfft", "32"], dict(nperseg=64, nfft=32)),
        (["--overlap", "1.5"], dict(overlap=1.5)),
        (["--window", "gauss"], dict(window="gauss")),
        (["--window", "tukey:2"], dict(window=("tukey", 2.0))),
        (["--nperseg", "4096"], dict(nperseg=4096)),
        (["--nperseg", "2000"], dict(nperseg=2000)),
        (["--inputs", "nope"], dict(inputs=["nope"])),
        (["--output", "9"], dict(output="9")),
        (["--inputs", "road_m,road_m"], dict(inputs=["road_m", "road_m"])),
        (["--inputs", "time_s"], dict(inputs=["time_s"])),
        (["--level", "1.5", "--nperseg", "256"], dict(level=1.5, nperseg=256)),
    ],
)
def test_errors_have_the_cli_message(cli, cli_args, kwargs):
    # The default channels' note names the option each front end's way.
    want = cli_message(cli, SMALL, *cli_args).replace("(no --inputs given)", "(no inputs= given)")
    assert miso_message(SMALL, **kwargs) == want


@pytest.mark.parametrize(
    "cli_args,kwargs,flag,keyword",
    [
        (["--fs", "400"], dict(fs=400), "--fs 400", "fs=400"),
        (["--fs=-1"], dict(fs=-1), "--fs must", "fs must"),
    ],
)
def test_option_errors_name_the_keyword_where_the_cli_names_the_flag(
    cli, cli_args, kwargs, flag, keyword
):
    # The same facts, each front end naming the option in its own syntax.
    want = cli_message(cli, SMALL, *cli_args)
    assert flag in want
    with pytest.raises(miso.OptionError) as caught:
        miso.coherence(SMALL, **kwargs)
    assert str(caught.value) == want.replace(flag, keyword)
    assert caught.value.option == "fs"


def test_file_errors_have_the_cli_message(cli, tmp_path):
    missing = tmp_path / "missing.csv"
    assert miso_message(missing) == cli_message(cli, missing)
    truncated = DATA / "rig" / "tdms" / "truncated.tdms"
    assert miso_message(truncated, nperseg=64) == cli_message(
        cli, truncated, "--nperseg", "64"
    ).replace("(--allow-truncated analyses", "(allow_truncated=True analyses")
    raw = tmp_path / "x.f64"
    np.zeros(10).tofile(raw)
    assert cli_message(cli, raw).endswith(": give --format f32|f64, --channels N and --fs HZ")
    assert miso_message(raw) == cli_message(cli, raw).replace(
        "give --format f32|f64, --channels N and --fs HZ",
        "pass format='f32'|'f64', channels=N and fs=…",
    )
    assert miso_message(raw, format="f64") == cli_message(cli, raw, "--format", "f64").replace(
        "need --channels N", "need channels=N"
    )
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n3,x\n")
    assert miso_message(bad, fs=1, nperseg=1) == cli_message(cli, bad, "--fs", "1", "--nperseg", "1")


def test_errors_are_value_errors():
    assert issubclass(miso.MisoError, ValueError)
    assert issubclass(miso.OptionError, miso.MisoError)
    with pytest.raises(ValueError):
        miso.coherence(SMALL, nperseg=0)
    with pytest.raises(TypeError):
        miso.coherence(SMALL, delimeter=";")
    # Usage errors, which the command line leaves to its argument parser.
    with pytest.raises(miso.OptionError, match=r"^invalid value 'cubic' for '--detrend'"):
        miso.coherence(SMALL, detrend="cubic")
    with pytest.raises(miso.OptionError, match=r"^invalid value 'xls' for '--format <FORMAT>'"):
        miso.coherence(SMALL, format="xls")
