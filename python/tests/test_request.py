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


RIG = DATA / "rig"


def test_a_file_object_is_read_as_its_file(cli):
    """A file's bytes in memory (``io.BytesIO``, an open binary file) give what its path
    gives, the format told by the object's name or by ``format=``."""
    import io

    want = cli.coherence(
        SMALL, "--nperseg", "256", "--derive", "v=diff(road_m)", "--inputs", "engine_n,v",
        "--output", "response_m",
    )
    options = dict(
        nperseg=256, derive={"v": "diff(road_m)"}, inputs=["engine_n", "v"],
        output="response_m",
    )
    unnamed = miso.coherence(io.BytesIO(SMALL.read_bytes()), **options)
    assert unnamed.source == "<bytes>"
    assert_same_frame(unnamed.to_pandas(), want)
    with open(SMALL, "rb") as handle:
        opened = miso.coherence(handle, **options)
    assert opened.source == str(SMALL)
    assert_same_frame(opened.to_pandas(), want)
    # A rig format: by format=, and by the name's extension.
    mat = RIG / "mat" / "rig_v73.mat"
    want_mat = cli.coherence(mat, "--nperseg", "256")
    got_mat = miso.coherence(io.BytesIO(mat.read_bytes()), nperseg=256, format="mat")
    assert_same_frame(got_mat.to_pandas(), want_mat)
    with open(mat, "rb") as handle:
        assert_same_frame(miso.coherence(handle, nperseg=256).to_pandas(), want_mat)
    # miso.read and the FRFs take one too.
    tdms = RIG / "tdms" / "rig.tdms"
    from_path = miso.read(tdms)
    from_bytes = miso.read(io.BytesIO(tdms.read_bytes()), format="tdms")
    assert from_bytes.names == from_path.names and from_bytes.units == from_path.units
    assert len(from_bytes) == len(from_path) > 0
    for name in from_path.names:
        assert from_bytes.column(name).tobytes() == from_path.column(name).tobytes()
    frf = dict(inputs=["engine_n"], outputs=["response_m"], nperseg=256)
    assert_same_frame(
        miso.frf(io.BytesIO(SMALL.read_bytes()), **frf).to_pandas(),
        miso.frf(SMALL, **frf).to_pandas(),
    )


def test_a_state_file_object_and_bad_bytes(cli, tmp_path):
    import io

    state = tmp_path / "small.state"
    assert cli.run("accumulate", SMALL, "--nperseg", "256", "-o", state).returncode == 0
    from_path = miso.coherence(state, inputs=["road_m", "engine_n"])
    with open(state, "rb") as handle:
        from_object = miso.coherence(handle, inputs=["road_m", "engine_n"])
    assert_same_frame(from_object.to_pandas(), from_path.to_pandas())
    # Bad bytes are refused as the same bad file is, naming the object.
    bad = io.BytesIO(b"x,y\n1,2\n3,oops\n")
    with pytest.raises(miso.FormatError, match=r"^<bytes>:3:2 \(column 'y'\)") as refused:
        miso.coherence(bad, fs=10.0, nperseg=2)
    assert refused.value.path == "<bytes>"
    bad_file = tmp_path / "bad.csv"
    bad_file.write_bytes(b"x,y\n1,2\n3,oops\n")
    with pytest.raises(miso.FormatError) as same:
        miso.coherence(bad_file, fs=10.0, nperseg=2)
    assert str(same.value).replace(str(bad_file), "<bytes>") == str(refused.value)


def test_run_ups_from_a_file_object(cli, tmp_path):
    import io

    run = tmp_path / "run.csv"
    made = cli.run("simulate", "--run-up", "800:1600", "--steps", "100000", "-o", run)
    assert made.returncode == 0, made.stderr
    orders = dict(columns=["heat_flux_w"], orders=[2], tacho="tacho_v", pulses_per_rev=1)
    from_path = miso.orders(run, **orders)
    assert len(from_path) > 0
    assert from_path.equals(miso.orders(io.BytesIO(run.read_bytes()), **orders))
    rpm_map = dict(
        inputs=["frame_z_m"], output="heat_flux_w", rpm_step=100, rpm="engine_speed_rpm",
        nperseg=1024,
    )
    with open(run, "rb") as handle:
        assert miso.rpm_map(handle, **rpm_map).equals(miso.rpm_map(run, **rpm_map))
