"""`miso.spectral_matrix` against `scipy.signal.csd`, pair by pair."""

import numpy as np
import pytest
import scipy.signal

import miso
from conftest import assert_same_bits, correlated

X = correlated(5000, channels=3, seed=11) + np.linspace(0.0, 3.0, 5000)[:, None]


def scipy_matrix(x, **options):
    p = x.shape[1]
    f = None
    rows = []
    for i in range(p):
        row = []
        for j in range(p):
            f, g = scipy.signal.csd(x[:, i], x[:, j], **options)
            row.append(g)
        rows.append(row)
    return f, np.transpose(np.array(rows), (2, 0, 1))


def assert_like_scipy(x, ours, scipy_options, rtol=1e-10):
    f, g = ours
    f_ref, g_ref = scipy_matrix(x, **scipy_options)
    np.testing.assert_allclose(f, f_ref, rtol=1e-14, atol=0)
    assert g.shape == g_ref.shape and g.dtype == np.complex128
    # Relative to the pair's scale sqrt(G_ii·G_jj) per bin (a cross-spectrum near zero has no
    # relative accuracy of its own), plus round-off of the largest values (bins that
    # detrending empties, such as DC, hold only round-off).
    auto = np.real(np.einsum("kii->ki", g_ref))
    scale = np.sqrt(auto[:, :, None] * auto[:, None, :])
    excess = np.abs(g - g_ref) - (rtol * scale + 1e-14 * scale.max())
    assert excess.max() <= 0, (np.abs(g - g_ref) / np.maximum(scale, 1e-300)).max()


WINDOWS = [
    ("hann", "hann"),
    ("hamming", "hamming"),
    ("blackman", "blackman"),
    ("boxcar", "boxcar"),
    ("flattop", "flattop"),
    (("tukey", 0.25), ("tukey", 0.25)),
    ("tukey:0.75", ("tukey", 0.75)),
    (("kaiser", 8), ("kaiser", 8)),
]


@pytest.mark.parametrize("window,scipy_window", WINDOWS, ids=[str(w[0]) for w in WINDOWS])
@pytest.mark.parametrize("detrend", ["constant", "linear", "none"])
@pytest.mark.parametrize("scaling", ["density", "spectrum"])
def test_windows_detrends_scalings(window, scipy_window, detrend, scaling):
    ours = miso.spectral_matrix(
        X, fs=250.0, nperseg=256, window=window, detrend=detrend, scaling=scaling
    )
    assert_like_scipy(
        X,
        ours,
        dict(
            fs=250.0,
            nperseg=256,
            window=scipy_window,
            detrend=False if detrend == "none" else detrend,
            scaling=scaling,
        ),
    )


@pytest.mark.parametrize(
    "nperseg,noverlap,nfft",
    [(256, 101, None), (256, 0, 512), (200, 37, 333), (255, 254, 1024), (1000, 500, 1001)],
)
def test_odd_overlaps_and_padding(nperseg, noverlap, nfft):
    ours = miso.spectral_matrix(X, fs=1.0, nperseg=nperseg, noverlap=noverlap, nfft=nfft)
    assert_like_scipy(X, ours, dict(fs=1.0, nperseg=nperseg, noverlap=noverlap, nfft=nfft))


def test_symmetric_window_is_fftbins_false():
    ours = miso.spectral_matrix(X, fs=10.0, nperseg=128, window="hamming", symmetric_window=True)
    window = scipy.signal.get_window("hamming", 128, fftbins=False)
    assert_like_scipy(X, ours, dict(fs=10.0, nperseg=128, window=window))


def test_memory_order_does_not_change_the_bits():
    c = np.ascontiguousarray(X)
    fortran = np.asfortranarray(X)
    strided = np.repeat(X, 2, axis=1)[:, ::2]
    want = miso.spectral_matrix(c, fs=2.0, nperseg=300)[1]
    for x in (fortran, strided, X.tolist()):
        assert_same_bits(miso.spectral_matrix(x, fs=2.0, nperseg=300)[1], want)


def test_one_channel_is_welch():
    f, g = miso.spectral_matrix(X[:, :1], fs=3.0, nperseg=512)
    f_ref, p_ref = scipy.signal.welch(X[:, 0], fs=3.0, nperseg=512)
    np.testing.assert_allclose(g[:, 0, 0].real, p_ref, rtol=1e-10)
    assert np.all(g[:, 0, 0].imag == 0)
