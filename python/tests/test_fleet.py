"""`miso.fleet`: one accumulator per file, merged in path order, with or without Dask."""

import numpy as np
import pandas as pd
import pytest

import miso
from conftest import assert_round_off_frame, assert_same_bits, assert_same_frame, correlated

FS = 1000.0
OPTIONS = dict(format="f64", channels=4, fs=FS, nperseg=256, names=["a", "b", "c", "y"])


@pytest.fixture(scope="module")
def fleet_files(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fleet")
    paths = []
    for n, rows in enumerate([5000, 3001, 4096, 7777, 2600, 5000]):
        path = directory / f"run{n}.f64"
        correlated(rows, channels=4, seed=100 + n).astype("<f8").tofile(path)
        paths.append(path)
    return paths


def test_a_fleet_is_the_merge_of_its_files(fleet_files):
    total = miso.fleet.accumulate(fleet_files, **OPTIONS)
    assert total.names == ["a", "b", "c", "y"]
    parts = []
    for path in fleet_files:
        x = np.fromfile(path, dtype="<f8").reshape(-1, 4)
        acc = miso.Accumulator(FS, 4, nperseg=256, names=OPTIONS["names"])
        acc.push(x)
        parts.append(acc)
    merged = parts[0].copy()
    for part in parts[1:]:
        merged.merge(part)
    assert_same_bits(total.spectral_matrix()[1], merged.spectral_matrix()[1])
    result = miso.fleet.coherence(fleet_files, inputs=["b", "a", "c"], output="y", **OPTIONS)
    assert result.inputs == ["b", "a", "c"]
    want = merged.coherence(["b", "a", "c"], "y")
    # The fleet streams the channels in the order b, a, c, y; the merged parts hold a, b, c, y.
    assert_round_off_frame(result.to_pandas(), want.to_pandas())
    assert result.segments == sum(p.segments for p in parts)


def test_one_file_fleet_is_the_file(fleet_files):
    path = fleet_files[0]
    got = miso.fleet.coherence([path], **OPTIONS)
    want = miso.coherence(path, **OPTIONS)
    assert_same_frame(got.to_pandas(), want.to_pandas())


def test_fleet_errors(fleet_files, tmp_path):
    with pytest.raises(miso.MisoError, match="unknown column 'q'"):
        miso.fleet.coherence(fleet_files, inputs=["q"], output="y", **OPTIONS)
    with pytest.raises(miso.MisoError, match="no files"):
        miso.fleet.accumulate([], **OPTIONS)
    first, second = tmp_path / "first.csv", tmp_path / "second.csv"
    x = correlated(600, channels=2)
    pd.DataFrame(x, columns=["a", "y"]).to_csv(first, index=False)
    pd.DataFrame(x, columns=["b", "y"]).to_csv(second, index=False)
    with pytest.raises(miso.MisoError, match="gives the channels b, y, .* gives a, y$"):
        miso.fleet.accumulate([first, second], fs=10, nperseg=64)
    with pytest.raises(miso.MisoError, match="Welch settings differ: sample rate"):
        a = miso.fleet.accumulate([first], fs=10, nperseg=64)
        a.merge(miso.fleet.accumulate([first], fs=20, nperseg=64))


def test_a_dask_cluster_gives_the_same_bits(fleet_files):
    distributed = pytest.importorskip("distributed")
    local = miso.fleet.coherence(fleet_files, output="y", **OPTIONS)
    local_sums = miso.fleet.accumulate(fleet_files, columns=["y", "a"], **OPTIONS)
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
        host="127.0.0.1",
    ) as cluster, distributed.Client(cluster) as client:
        remote = miso.fleet.coherence(fleet_files, output="y", client=client, **OPTIONS)
        remote_sums = miso.fleet.accumulate(
            fleet_files, columns=["y", "a"], client=client, **OPTIONS
        )
        with pytest.raises(miso.MisoError, match="unknown column 'q'"):
            miso.fleet.coherence(fleet_files, output="q", client=client, **OPTIONS)
    assert_same_frame(remote.to_pandas(), local.to_pandas())
    assert remote_sums.to_bytes() == local_sums.to_bytes()
    assert remote_sums.names == ["y", "a"]
    assert isinstance(local.to_pandas(), pd.DataFrame)
