"""`miso.Accumulator`: blocking, pickling and merging leave the bits alone."""

import pickle

import numpy as np
import pytest

import miso
from conftest import assert_same_bits, assert_same_frame, correlated

X = correlated(3000, channels=3, seed=5)
OPTIONS = dict(nperseg=128, noverlap=50, window="hamming", detrend="linear")


def fed(blocks, x=X, **options):
    acc = miso.Accumulator(100.0, x.shape[1], **{**OPTIONS, **options})
    for start in range(0, len(x), blocks):
        acc.push(x[start:start + blocks])
    return acc


@pytest.mark.parametrize("block", [1, 7, 1000, len(X)])
def test_any_block_size_gives_the_same_bits(block):
    f, want = miso.spectral_matrix(X, 100.0, **OPTIONS)
    got_f, got = fed(block).spectral_matrix()
    assert_same_bits(got_f, f)
    assert_same_bits(got, want)


def test_block_memory_order_does_not_matter():
    acc = miso.Accumulator(100.0, 3, **OPTIONS)
    acc.push(np.asfortranarray(X[:1001]))
    acc.push(X[1001:2002][:, [0, 1, 2]].copy(order="C"))
    acc.push(np.repeat(X[2002:], 2, axis=1)[:, ::2])
    assert_same_bits(acc.spectral_matrix()[1], miso.spectral_matrix(X, 100.0, **OPTIONS)[1])


def test_a_pickled_half_filled_accumulator_continues_exactly():
    acc = miso.Accumulator(100.0, 3, names=["a", "b", "y"], **OPTIONS)
    acc.push(X[:1234])
    restored = pickle.loads(pickle.dumps(acc))
    assert restored.names == ["a", "b", "y"]
    assert restored.samples == 1234
    restored.push(X[1234:])
    acc.push(X[1234:])
    want = miso.spectral_matrix(X, 100.0, **OPTIONS)[1]
    assert_same_bits(restored.spectral_matrix()[1], want)
    assert_same_bits(acc.spectral_matrix()[1], want)
    # Raw WelchState bytes too, and spectral_matrix() did not stop the stream.
    again = miso.Accumulator.from_bytes(acc.to_bytes())
    assert again.to_bytes() == acc.to_bytes()
    assert acc.to_bytes()[:8] == miso.STATE_MAGIC


def test_merge_is_the_segment_weighted_mean():
    parts = [X[:1100], X[1100:2500], X[2500:]]
    accs = [fed(len(p), x=p) for p in parts]
    matrices = [a.spectral_matrix()[1] for a in accs]
    segments = [a.segments for a in accs]
    total = accs[0].copy()
    for other in accs[1:]:
        total.merge(other)
    assert total.segments == sum(segments)
    weighted = sum(n * g for n, g in zip(segments, matrices)) / sum(segments)
    got = total.spectral_matrix()[1]
    np.testing.assert_allclose(got, weighted, rtol=1e-12, atol=1e-12 * np.abs(weighted).max())
    # Merging left the others alone, and the bits depend on the order of merges only.
    assert accs[1].segments == segments[1]
    again = accs[0].copy().merge(accs[1]).merge(accs[2])
    assert_same_bits(again.spectral_matrix()[1], got)


def test_merge_refuses_other_settings():
    a = miso.Accumulator(100.0, 3, nperseg=128)
    with pytest.raises(miso.MisoError, match="^Welch settings differ: nperseg is 128 here, 64 in the other estimate$"):
        a.merge(miso.Accumulator(100.0, 3, nperseg=64))
    with pytest.raises(miso.MisoError, match="^Welch settings differ: channels"):
        a.merge(miso.Accumulator(100.0, 2, nperseg=128))
    with pytest.raises(miso.MisoError, match="^Welch settings differ: sample rate"):
        a.merge(miso.Accumulator(200.0, 3, nperseg=128))
    with pytest.raises(miso.MisoError, match="^Welch settings differ: window"):
        a.merge(miso.Accumulator(100.0, 3, nperseg=128, window="boxcar"))


def test_coherence_of_an_accumulator_is_the_in_memory_analysis():
    names = ["a", "b", "y"]
    acc = fed(500)
    acc.names = names
    by_index = acc.coherence([0, 1], 2, level=0.9)
    by_name = acc.coherence(["a", "b"], "y", level=0.9)
    want = miso.coherence(X, fs=100.0, names=names, level=0.9, **OPTIONS)
    assert_same_frame(by_index.to_pandas(), want.to_pandas())
    assert_same_frame(by_name.to_pandas(), want.to_pandas())
    assert by_index.inputs == ["a", "b"]


@pytest.mark.parametrize(
    "keys",
    [
        {},
        {"output": "a"},
        {"inputs": "y", "output": 0},
        {"inputs": ["3", 0], "output": "b"},
        {"inputs": [np.int64(2)], "output": "1"},
    ],
)
def test_an_accumulator_chooses_its_channels_as_the_in_memory_analysis_does(keys):
    # The same keys given to the analysis of the same columns in memory (the pipeline's
    # request, as the command line's) choose the same channels.
    names = ["a", "b", "y"]
    acc = fed(500)
    acc.names = names
    got = acc.coherence(level=0.9, **keys)
    want = miso.coherence(X, fs=100.0, names=names, level=0.9, **keys, **OPTIONS)
    assert got.inputs == want.inputs
    assert got.output == want.output
    # The accumulator conditions its whole matrix, the analysis streams the chosen channels
    # in their order: the same estimate to rounding.
    got, want = got.to_pandas(), want.to_pandas()
    assert list(got.columns) == list(want.columns)
    np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), rtol=1e-12, atol=1e-300)


def test_an_accumulator_refuses_the_channels_the_command_line_refuses():
    acc = fed(500)
    acc.names = ["a", "b", "y"]
    with pytest.raises(
        miso.ChannelError,
        match=r"^<accumulator>: column index 3 does not exist: the data has 3 columns \(a, b, y\)$",
    ):
        acc.coherence([3])
    with pytest.raises(miso.ChannelError, match="column index -1 does not exist"):
        acc.coherence(output=-1)
    with pytest.raises(miso.ChannelError, match=r"^<accumulator>: unknown column 'z' \(columns: a, b, y\)$"):
        acc.coherence(["z"])
    with pytest.raises(
        miso.ChannelError,
        match="^<accumulator>: column 'a' is used twice among the inputs and the output$",
    ):
        acc.coherence(["a", 0], "y")
    with pytest.raises(miso.ChannelError, match="column 'y' is used twice"):
        acc.coherence(["y"])
    one = miso.Accumulator(100.0, 1, **OPTIONS)
    with pytest.raises(miso.ChannelError, match="^<accumulator>: no input columns"):
        one.coherence()


def test_accumulator_errors():
    with pytest.raises(miso.MisoError, match="^at least one channel is needed$"):
        miso.Accumulator(1.0, 0)
    with pytest.raises(miso.MisoError, match="^invalid spectral parameters: sampling frequency"):
        miso.Accumulator(0.0, 1)
    acc = miso.Accumulator(1.0, 2, nperseg=16)
    with pytest.raises(miso.MisoError, match="a block of 3 columns for an accumulator of 2 channels"):
        acc.push(np.zeros((10, 3)))
    with pytest.raises(miso.MisoError, match=r"^channel 1, sample 3: value inf is not finite$"):
        acc.push(np.array([[0, 0], [0, 0], [0, 0], [0, np.inf]], dtype=float))
    with pytest.raises(miso.MisoError, match="^not enough samples: one segment needs 16, got 0$"):
        acc.spectral_matrix()
    with pytest.raises(miso.MisoError, match="^Welch state has format version 0; this library reads version 2$"):
        miso.Accumulator.from_bytes(b"MISOWLCH" + bytes(20))
    with pytest.raises(miso.MisoError, match="too few averages"):
        acc.push(np.zeros((16, 2)))
        acc.coherence([0], 1)
