"""What the analysis request gives Python beyond the in-memory and file routes it had:
derived channels and state files of `spectral accumulate`, each checked against the
`spectral` binary on the same input."""

import pytest

import miso
from conftest import assert_round_off_frame, DATA, assert_same_frame, read_csv

SMALL = DATA / "miso_small.csv"


def test_derived_channel_of_a_file_is_the_command_lines(cli):
    want = cli.coherence(
        SMALL, "--nperseg", "256", "--derive", "v=diff(road_m)", "--derive",
        "e2=engine_n^2", "--inputs", "engine_n,v,e2", "--output", "response_m",
    )
    got = miso.coherence(
        SMALL, nperseg=256, derive={"v": "diff(road_m)", "e2": "engine_n^2"},
        inputs=["engine_n", "v", "e2"], output="response_m",
    )
    assert got.inputs == ["engine_n", "v", "e2"]
    assert_same_frame(got.to_pandas(), want)
    # The command line's spelling, NAME=EXPR, is taken too.
    same = miso.coherence(
        SMALL, nperseg=256, derive=["v=diff(road_m)", "e2=engine_n^2"],
        inputs=["engine_n", "v", "e2"], output="response_m",
    )
    assert_same_frame(same.to_pandas(), want)


def test_derived_channel_of_a_data_frame_is_the_files(cli):
    want = cli.coherence(
        SMALL, "--nperseg", "256", "--derive", "a=integral(engine_n)", "--output", "a",
    )
    got = miso.coherence(
        read_csv(SMALL), nperseg=256, derive={"a": "integral(engine_n)"}, output="a"
    )
    assert got.output == "a" and got.inputs == ["engine_n", "road_m", "response_m"]
    assert_same_frame(got.to_pandas(), want)


def test_bad_derived_channel_names_the_expression():
    with pytest.raises(miso.OptionError, match="derive: "):
        miso.coherence(SMALL, nperseg=256, derive={"v": "diff(nope)"})


def test_state_file_is_analysed_as_its_recording(cli, tmp_path):
    state = tmp_path / "small.state"
    run = cli.run("accumulate", SMALL, "--nperseg", "256", "-o", state)
    assert run.returncode == 0, run.stderr
    want = cli.coherence(SMALL, "--nperseg", "256", "--inputs", "road_m,engine_n")
    got = miso.coherence(state, inputs=["road_m", "engine_n"])
    assert got.source == str(state)
    assert got.inputs == ["road_m", "engine_n"] and got.output == "response_m"
    # The state holds every channel, the recording's route the chosen ones: the products
    # sum in another channel order, equal to round-off.
    assert_round_off_frame(got.to_pandas(), want)
    assert_same_frame(cli.coherence(state, "--inputs", "road_m,engine_n"), got.to_pandas())


def test_state_file_refuses_other_settings_and_derived_channels(cli, tmp_path):
    state = tmp_path / "small.state"
    assert cli.run("accumulate", SMALL, "--nperseg", "256", "-o", state).returncode == 0
    with pytest.raises(
        miso.MisoError, match=r"other settings: nperseg=512 \(the state's is 256\)"
    ):
        miso.coherence(state, nperseg=512)
    with pytest.raises(miso.MisoError, match="finished Welch sums"):
        miso.coherence(state, derive={"v": "diff(road_m)"})
    # The state's own settings are accepted when given.
    assert miso.coherence(state, nperseg=256).segments > 0
    assert miso.coherence(state).fs == 500.0
