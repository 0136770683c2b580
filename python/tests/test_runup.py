"""`miso.rpm_map` and `miso.orders` against `spectral rpm-map` and `spectral orders` on the
same file (one library computes both: the same bits), the in-memory route against the file
route, a constant-speed map against `miso.coherence`, an order cut against the amplitude of
the sinusoid it tracks, and the exception classes of bad keywords and bad speeds.

The run-up is synthesised here: 8 s at 1 kHz sweeping 900 → 2400 rpm, a once-per-revolution
tacho pulse train, two correlated inputs and an output driven by both plus a second-order
sinusoid."""

import numpy as np
import pandas as pd
import pytest

import miso
from conftest import read_csv

FS = 1000.0
ROWS = 8000
ORDER2_AMPLITUDE = 0.3



# Keyword values `miso.orders` refuses, with the keyword each error names.
BAD_ORDERS_KEYWORDS = [
    (dict(amplitude="rmsx"), "amplitude"),
    (dict(orders=[-1.0]), "orders"),
    (dict(orders=[]), "orders"),
    (dict(revolutions=0), "revolutions"),
    (dict(samples_per_rev=3), "samples_per_rev"),
    (dict(rpm_step=-50), "rpm_step"),
]

def _run_up(rows=ROWS, start=900.0, end=2400.0, seed=3):
    t = np.arange(rows) / FS
    rpm = start + (end - start) * t / t[-1]
    # The crank angle, revolutions: the integral of rpm / 60 (trapezoidal, exact for a ramp).
    revs = np.concatenate([[0.0], np.cumsum(0.5 * (rpm[1:] + rpm[:-1]) / 60.0 / FS)])
    tacho = np.where(revs % 1.0 < 0.2, 5.0, 0.0)
    rng = np.random.default_rng(seed)
    x1 = rng.standard_normal(rows)
    x2 = 0.5 * x1 + rng.standard_normal(rows)
    y = (x1 + 0.5 * np.roll(x2, 1) + 0.1 * rng.standard_normal(rows)
         + ORDER2_AMPLITUDE * np.sin(2 * np.pi * 2.0 * revs))
    return pd.DataFrame({"time_s": t, "x1": x1, "x2": x2, "y": y, "rpm_rpm": rpm,
                         "tacho_v": tacho})


@pytest.fixture(scope="module")
def run_up(tmp_path_factory):
    frame = _run_up()
    path = tmp_path_factory.mktemp("runup") / "run.csv"
    frame.to_csv(path, index=False, float_format="%.17g")
    return path, frame


def _cli_csv(cli, *args):
    out = cli.tmp_path / "cli.csv"
    run = cli.run(*args, "-o", out)
    assert run.returncode == 0, run.stderr
    return read_csv(out)


def assert_equal_frames(got, want):
    """Same columns in the same order, every value the same double (NaN where NaN)."""
    assert list(got.columns) == list(want.columns)
    assert len(got) == len(want) > 0
    for name in want.columns:
        a = got[name].to_numpy(dtype=float)
        b = want[name].to_numpy(dtype=float)
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        assert same.all(), (name, np.flatnonzero(~same)[:3], a[~same][:3], b[~same][:3])


MAP_FLAGS = ["--inputs", "x1,x2", "--output", "y", "--nperseg", "256"]


def test_rpm_map_from_a_tacho_is_the_command_lines_csv(cli, run_up):
    path, _ = run_up
    want = _cli_csv(cli, "rpm-map", path, "--tacho", "tacho_v", "--pulses-per-rev", "1",
                    "--rpm-step", "100", *MAP_FLAGS)
    got = miso.rpm_map(path, inputs=["x1", "x2"], output="y", tacho="tacho_v",
                       pulses_per_rev=1, rpm_step=100, nperseg=256)
    assert list(got.columns) == [
        "rpm", "frequency_hz", "averages", "output_psd", "ordinary_x1", "ordinary_x2",
        "partial_x1", "partial_x2", "multiple", "significance_ordinary", "significance_x1",
        "significance_x2", "significance_multiple", "segments",
    ]
    assert got["segments"].dtype == np.int64
    assert_equal_frames(got, want)
    # Every bin of the sweep, in rising rpm.
    bins = got["rpm"].unique()
    assert bins[0] <= 1000 and bins[-1] >= 2300 and np.all(np.diff(bins) == 100)


def test_rpm_map_options_as_the_command_line(cli, run_up):
    path, _ = run_up
    want = _cli_csv(cli, "rpm-map", path, "--rpm", "rpm_rpm", "--rpm-step", "200",
                    "--rpm-range", "800:3000", "--level", "0.9", "--window", "hamming",
                    "--overlap", "0.75", *MAP_FLAGS)
    got = miso.rpm_map(path, inputs=["x1", "x2"], output="y", rpm="rpm_rpm", rpm_step=200,
                       rpm_range=(800, 3000), level=0.9, window="hamming", overlap=0.75,
                       nperseg=256)
    assert_equal_frames(got, want)
    # The range's empty bins are written, with NaN analyses.
    assert got["rpm"].min() == 800 and got["rpm"].max() == 3000
    empty = got[got["segments"] == 0]
    assert len(empty) > 0 and empty["multiple"].isna().all()


def test_rpm_map_in_the_order_domain_is_the_command_lines_csv(cli, run_up):
    path, _ = run_up
    want = _cli_csv(cli, "rpm-map", path, "--rpm", "rpm_rpm", "--rpm-step", "250",
                    "--domain", "order", "--samples-per-rev", "32", "--inputs", "x1",
                    "--output", "y", "--nperseg", "128")
    got = miso.rpm_map(path, inputs="x1", output="y", rpm="rpm_rpm", rpm_step=250,
                       domain="order", samples_per_rev=32, nperseg=128)
    assert list(got.columns)[:2] == ["rpm", "order"]
    assert_equal_frames(got, want)


def test_rpm_map_in_memory_equals_the_file(run_up):
    path, frame = run_up
    keywords = dict(inputs=["x1", "x2"], output="y", tacho="tacho_v", pulses_per_rev=1,
                    rpm_step=100, nperseg=256)
    from_file = miso.rpm_map(path, **keywords)
    # A DataFrame with its time column, and a dict of arrays with fs: the same map.
    assert_equal_frames(miso.rpm_map(frame, **keywords), from_file)
    columns = {name: frame[name].to_numpy() for name in frame.columns if name != "time_s"}
    assert_equal_frames(miso.rpm_map(columns, fs=FS, **keywords), from_file)
    # Column keys as 0-based positions of the dict (x1, x2, y, rpm_rpm, tacho_v).
    by_index = dict(keywords, inputs=[0, 1], output=2, tacho=4)
    assert_equal_frames(miso.rpm_map(columns, fs=FS, **by_index), from_file)


def test_a_constant_speed_map_is_the_coherence_of_the_record():
    frame = _run_up(rows=6000, start=1500.0, end=1500.0)
    data = {name: frame[name].to_numpy() for name in ("x1", "x2", "y", "rpm_rpm")}
    got = miso.rpm_map(data, fs=FS, inputs=["x1", "x2"], output="y", rpm="rpm_rpm",
                       rpm_step=50, nperseg=512)
    assert got["rpm"].unique().tolist() == [1500.0]
    want = miso.coherence(data, fs=FS, inputs=["x1", "x2"], output="y", nperseg=512)
    np.testing.assert_array_equal(got["frequency_hz"], want.frequency_hz)
    assert got["segments"].iloc[0] == want.segments
    np.testing.assert_allclose(got["output_psd"], want.output_psd, rtol=1e-12)
    np.testing.assert_allclose(got["multiple"], want.multiple, rtol=1e-12)
    for x in ("x1", "x2"):
        np.testing.assert_allclose(got[f"ordinary_{x}"], want.ordinary[x], rtol=1e-12)
        np.testing.assert_allclose(got[f"partial_{x}"], want.partial[x], rtol=1e-12)


def test_orders_are_the_command_lines_csv(cli, run_up):
    path, _ = run_up
    want = _cli_csv(cli, "orders", path, "--tacho", "tacho_v", "--pulses-per-rev", "1",
                    "--columns", "y,x1", "--orders", "2,4.5", "--rpm-step", "100")
    got = miso.orders(path, tacho="tacho_v", pulses_per_rev=1, columns=["y", "x1"],
                      orders=[2.0, 4.5], rpm_step=100)
    assert list(got.columns) == ["rpm", "y_order_2", "y_order_4.5", "x1_order_2",
                                 "x1_order_4.5", "blocks"]
    assert got["blocks"].dtype == np.int64
    assert_equal_frames(got, want)

    want = _cli_csv(cli, "orders", path, "--rpm", "rpm_rpm", "--columns", "y",
                    "--orders", "2", "--amplitude", "peak", "--revolutions", "8",
                    "--samples-per-rev", "64", "--rpm-range", "1000:2000")
    got = miso.orders(path, rpm="rpm_rpm", columns="y", orders=[2], amplitude="peak",
                      revolutions=8, samples_per_rev=64, rpm_range=(1000, 2000))
    assert_equal_frames(got, want)


def test_order_spectra_are_the_command_lines_csv(cli, run_up):
    path, frame = run_up
    want = _cli_csv(cli, "orders", path, "--rpm", "rpm_rpm", "--columns", "y,x2",
                    "--spectrum", "--rpm-step", "300")
    got = miso.orders(path, rpm="rpm_rpm", columns=["y", "x2"], spectrum=True, rpm_step=300)
    assert list(got.columns) == ["rpm", "order", "y", "x2", "blocks"]
    assert_equal_frames(got, want)
    assert_equal_frames(
        miso.orders(frame, rpm="rpm_rpm", columns=["y", "x2"], spectrum=True, rpm_step=300),
        got,
    )


def test_the_second_order_cut_is_the_sinusoids_rms():
    # The output alone carries a sinusoid at order 2 of amplitude A: its RMS cut is A/√2,
    # whatever the speed (the noise and the inputs add little on one order line).
    frame = _run_up(rows=20000, start=1200.0, end=1800.0)
    revs = np.concatenate([[0.0], np.cumsum(0.5 * (frame["rpm_rpm"].to_numpy()[1:]
                                                   + frame["rpm_rpm"].to_numpy()[:-1]) / 60 / FS)])
    data = {"s": ORDER2_AMPLITUDE * np.sin(4 * np.pi * revs), "rpm": frame["rpm_rpm"].to_numpy()}
    cuts = miso.orders(data, fs=FS, rpm="rpm", columns="s", orders=[2], rpm_step=100)
    inner = cuts[cuts["blocks"] > 2]["s_order_2"].to_numpy()
    assert len(inner) >= 4
    np.testing.assert_allclose(inner, ORDER2_AMPLITUDE / np.sqrt(2), rtol=0.01)
    peak = miso.orders(data, fs=FS, rpm="rpm", columns="s", orders=[2], rpm_step=100,
                       amplitude="peak")
    np.testing.assert_allclose(peak["s_order_2"], cuts["s_order_2"] * np.sqrt(2), rtol=1e-12)


def test_bad_keywords_and_speeds_raise_their_classes(run_up):
    path, frame = run_up
    base = dict(inputs=["x1"], output="y", rpm="rpm_rpm", rpm_step=100, nperseg=256)
    for bad, option in [
        (dict(rpm_step=0), "rpm_step"),
        (dict(rpm_step=float("nan")), "rpm_step"),
        (dict(rpm_range=(2000, 1000)), "rpm_range"),
        (dict(level=1.5), "level"),
        (dict(rpm=None, tacho="tacho_v", pulses_per_rev=0), None),
        (dict(domain="order", samples_per_rev=2), "samples_per_rev"),
    ]:
        with pytest.raises(miso.OptionError) as error:
            miso.rpm_map(path, **dict(base, **bad))
        if option is not None:
            assert error.value.option == option, (bad, error.value.option)
    with pytest.raises(miso.OptionError):
        miso.rpm_map(path, **dict(base, rpm=None))  # no speed
    with pytest.raises(miso.OptionError):
        miso.rpm_map(path, **dict(base, domain="angle"))
    with pytest.raises(miso.ChannelError):
        miso.rpm_map(path, **dict(base, rpm="no_such_channel"))
    # A tacho without pulses, a speed that is not positive: the data's fault.
    data = {name: frame[name].to_numpy() for name in ("x1", "y", "rpm_rpm")}
    data["flat_v"] = np.ones(ROWS)
    with pytest.raises(miso.DataError, match="tacho 'flat_v'"):
        miso.rpm_map(data, fs=FS, **dict(base, rpm=None, tacho="flat_v", pulses_per_rev=1))
    data["negative_rpm"] = -data["rpm_rpm"]
    with pytest.raises(miso.DataError, match="speed channel 'negative_rpm'") as error:
        miso.rpm_map(data, fs=FS, **dict(base, rpm="negative_rpm"))
    assert error.value.sample == 0

    cuts = dict(columns="y", orders=[2], rpm="rpm_rpm")
    for bad, option in BAD_ORDERS_KEYWORDS:
        with pytest.raises(miso.OptionError) as error:
            miso.orders(path, **dict(cuts, **bad))
        assert error.value.option == option, (bad, error.value.option)
    with pytest.raises(miso.OptionError, match="Nyquist"):
        miso.orders(path, **dict(cuts, orders=[40], samples_per_rev=16))
    with pytest.raises(miso.DataError, match="speed channel 'x1'"):
        miso.orders(path, **dict(cuts, rpm="x1"))


def test_pulses_per_rev_with_a_speed_channel_is_an_option_error(run_up):
    path, _ = run_up
    base = dict(inputs=["x1"], output="y", rpm="rpm_rpm", rpm_step=100, nperseg=256)
    for call, keywords in [(miso.rpm_map, base),
                           (miso.orders, dict(columns="y", orders=[2], rpm="rpm_rpm"))]:
        for extra, option in [(dict(pulses_per_rev=2), "pulses_per_rev"),
                              (dict(pulses_per_rev=1), "pulses_per_rev"),
                              (dict(tacho_level=2.5), "tacho_level")]:
            with pytest.raises(miso.OptionError) as error:
                call(path, **dict(keywords, **extra))
            assert error.value.option == option
            assert option in str(error.value) and "rpm=" in str(error.value), str(error.value)


def test_keywords_are_checked_before_a_dataframe_is_converted():
    # Converting this frame fails (a text column): a bad keyword must be named first.
    frame = pd.DataFrame({"x1": ["a", "b"] * 50, "y": np.ones(100), "rpm_rpm": np.ones(100),
                          "tacho_v": np.ones(100)})
    base = dict(inputs=["x1"], output="y", rpm="rpm_rpm", rpm_step=100)
    for bad, option in [
        (dict(rpm_step=0), "rpm_step"),
        (dict(rpm_range=(2000, 1000)), "rpm_range"),
        (dict(level=1.5), "level"),
        (dict(domain="order", samples_per_rev=2), "samples_per_rev"),
        (dict(domain="angle"), "domain"),
        (dict(pulses_per_rev=1), "pulses_per_rev"),
        (dict(rpm=None, tacho="tacho_v", pulses_per_rev=0), "pulses_per_rev"),
        (dict(rpm=None, tacho="tacho_v", pulses_per_rev=1, tacho_level=float("inf")), "tacho_level"),
    ]:
        with pytest.raises(miso.OptionError) as error:
            miso.rpm_map(frame, fs=FS, **dict(base, **bad))
        assert error.value.option == option, (bad, str(error.value))
    cuts = dict(columns="x1", orders=[2], rpm="rpm_rpm")
    for bad, option in BAD_ORDERS_KEYWORDS + [(dict(pulses_per_rev=2), "pulses_per_rev")]:
        with pytest.raises(miso.OptionError) as error:
            miso.orders(frame, fs=FS, **dict(cuts, **bad))
        assert error.value.option == option, (bad, str(error.value))
    # With good keywords the frame's own fault is what is reported.
    with pytest.raises(miso.DataError, match="not numeric"):
        miso.rpm_map(frame, fs=FS, **base)
