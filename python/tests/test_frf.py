"""`spectral frf` against the textbook formulas evaluated with numpy on `scipy.signal.csd`'s
matrix: H1, H2 and Hv of one input (Hv from numpy's eigenvector of the 2 × 2 matrix), the
MIMO H1 and H2 by `numpy.linalg.solve` per bin, Hv by `numpy.linalg.eigh` per output."""

import numpy as np
import pandas as pd
import pytest
import scipy.signal
import scipy.stats

from conftest import read_csv

FS = 200.0
NPERSEG = 128
NAMES = ["x1", "x2", "y1", "y2"]


def record(rows=20000, seed=3):
    """Two correlated inputs; two outputs, each a filter of both, with noise."""
    rng = np.random.default_rng(seed)
    x1 = rng.standard_normal(rows)
    x2 = 0.6 * x1 + rng.standard_normal(rows)
    y1 = scipy.signal.lfilter([1.0, 0.5], [1.0], x1) + scipy.signal.lfilter([-0.3, 0.2], [1.0, -0.4], x2)
    y2 = scipy.signal.lfilter([0.2, -0.7], [1.0], x1) + scipy.signal.lfilter([0.9], [1.0, 0.5], x2)
    y1 += 0.3 * rng.standard_normal(rows)
    y2 += 0.3 * rng.standard_normal(rows)
    return np.column_stack([x1, x2, y1, y2])


@pytest.fixture(scope="module")
def data_file(tmp_path_factory):
    x = record()
    path = tmp_path_factory.mktemp("frf") / "rig.csv"
    frame = pd.DataFrame(x, columns=NAMES)
    frame.insert(0, "time_s", np.arange(len(x)) / FS)
    # 17 significant digits: the doubles exactly.
    frame.to_csv(path, index=False, float_format="%.17g")
    return path, x


def scipy_matrix(x):
    p = x.shape[1]
    g = np.empty((NPERSEG // 2 + 1, p, p), dtype=complex)
    for i in range(p):
        for j in range(p):
            f, g[:, i, j] = scipy.signal.csd(x[:, i], x[:, j], fs=FS, nperseg=NPERSEG)
    return f, g


def run_frf(cli, path, *args):
    out = cli.tmp_path / "frf.csv"
    run = cli.run("frf", path, "--nperseg", NPERSEG, *args, "-o", out)
    assert run.returncode == 0, run.stderr
    return read_csv(out)


def h_of(table, y, x):
    return table[f"{y}/{x}_re"].to_numpy() + 1j * table[f"{y}/{x}_im"].to_numpy()


def assert_close(got, want, rtol=1e-12):
    # Bin 0 is emptied by detrending (round-off only): compare the others.
    got, want = got[1:], want[1:]
    err = np.abs(got - want) / np.abs(want)
    assert err.max() < rtol, err.max()


def test_single_input_estimators_are_the_formulas_on_scipys_csd(cli, data_file):
    path, x = data_file
    f, g = scipy_matrix(x[:, [0, 2]])
    gxx, gxy, gyx, gyy = g[:, 0, 0].real, g[:, 0, 1], g[:, 1, 0], g[:, 1, 1].real
    tables = {e: run_frf(cli, path, "--inputs", "x1", "--outputs", "y1", "--estimator", e)
              for e in ["h1", "h2", "hv"]}
    np.testing.assert_allclose(tables["h1"]["frequency_hz"], f, rtol=1e-15)
    assert_close(h_of(tables["h1"], "y1", "x1"), gxy / gxx)
    assert_close(h_of(tables["h2"], "y1", "x1"), gyy / gyx)
    # Hv: the eigenvector v of the smallest eigenvalue of [[G_xx, G_xy], [G_yx, G_yy]],
    # H = -v_x / v_y.
    _, vectors = np.linalg.eigh(g)
    v = vectors[:, :, 0]
    assert_close(h_of(tables["hv"], "y1", "x1"), -v[:, 0] / v[:, 1], rtol=1e-11)
    coherence = np.abs(gxy) ** 2 / (gxx * gyy)
    np.testing.assert_allclose(tables["h1"]["coherence_y1"][1:], coherence[1:], rtol=1e-12)
    # Bendat & Piersol: eps = sqrt(1 - g2) / (|g| sqrt(2 n_d)), phase sd the same, in radians.
    t = tables["h1"]
    eps = t["y1/x1_magnitude_random_error"].to_numpy()
    n_d = (1 - coherence[5]) / (coherence[5] * 2 * eps[5] ** 2)
    np.testing.assert_allclose(
        eps[1:-1], np.sqrt((1 - coherence) / (coherence * 2 * n_d))[1:-1], rtol=1e-10
    )
    np.testing.assert_array_equal(t["y1/x1_phase_sd_rad"], t["y1/x1_magnitude_random_error"])
    magnitude = np.abs(gxy / gxx)
    np.testing.assert_allclose(t["y1/x1_magnitude"][1:], magnitude[1:], rtol=1e-12)
    np.testing.assert_allclose(t["y1/x1_phase_rad"][1:], np.angle(gxy / gxx)[1:], rtol=1e-10, atol=1e-13)
    z = scipy.stats.norm.ppf(0.975)
    np.testing.assert_allclose(t["y1/x1_magnitude_upper"][1:], (magnitude * (1 + z * eps))[1:], rtol=1e-10)


def test_mimo_estimators_are_numpy_linalg_per_bin(cli, data_file):
    path, x = data_file
    f, g = scipy_matrix(x)
    gxx, gxy, gyx, gyy = g[:, :2, :2], g[:, :2, 2:], g[:, 2:, :2], g[:, 2:, 2:]
    args = ["--inputs", "x1,x2", "--outputs", "y1,y2"]
    h1 = np.linalg.solve(gxx, gxy)  # (bins, input, output)
    h2 = np.linalg.solve(gyx, gyy)
    t1 = run_frf(cli, path, *args)
    t2 = run_frf(cli, path, *args, "--estimator", "h2")
    tv = run_frf(cli, path, *args, "--estimator", "hv")
    for j, y in enumerate(["y1", "y2"]):
        eigen_vectors = np.linalg.eigh(g[:, [0, 1, 2 + j]][:, :, [0, 1, 2 + j]])[1][:, :, 0]
        hv = -eigen_vectors[:, :2] / eigen_vectors[:, 2:]
        for i, xn in enumerate(["x1", "x2"]):
            assert_close(h_of(t1, y, xn), h1[:, i, j])
            assert_close(h_of(t2, y, xn), h2[:, i, j], rtol=1e-11)
            assert_close(h_of(tv, y, xn), hv[:, i], rtol=1e-10)
        multiple = np.einsum("ki,ki->k", gxy[:, :, j].conj(), h1[:, :, j]).real / gyy[:, j, j].real
        np.testing.assert_allclose(t1[f"coherence_{y}"][1:], multiple[1:], rtol=1e-12)
    assert list(t1.columns[:9]) == [
        "frequency_hz", "y1/x1_re", "y1/x1_im", "y1/x1_magnitude", "y1/x1_phase_rad",
        "y1/x1_magnitude_random_error", "y1/x1_phase_sd_rad", "y1/x1_magnitude_lower",
        "y1/x1_magnitude_upper",
    ]
    assert list(t1.columns[-2:]) == ["coherence_y1", "coherence_y2"]


def test_bad_requests_are_one_line_errors(cli, data_file):
    path, _ = data_file
    message = cli.error("frf", path, "--inputs", "x1,x2", "--outputs", "y1", "--estimator", "h2",
                        "-o", cli.tmp_path / "out.csv")
    assert "H2 with 2 inputs needs at least 2 outputs, got 1" in message
    assert not (cli.tmp_path / "out.csv").exists()
    message = cli.error("frf", path, "--inputs", "x1", "--outputs", "nope", "-o", cli.tmp_path / "out.csv")
    assert "nope" in message
    message = cli.error("frf", path, "--inputs", "x1", "--outputs", "y1", "--level", "1.5",
                        "-o", cli.tmp_path / "out.csv")
    assert "1.5" in message


@pytest.mark.parametrize("binary", [False, True], ids=["58", "58b"])
def test_pyuff_reads_the_uff_written(cli, data_file, binary):
    import pyuff
    path, _ = data_file
    args = ["--inputs", "x1,x2", "--outputs", "y1,y2", "--nperseg", NPERSEG]
    out = cli.tmp_path / "frf.uff"
    extra = ["--uff-binary"] if binary else []
    run = cli.run("frf", path, *args, "--with-coherence", "--nodes", "x1=11:+X,y2=22:-3", *extra, "-o", out)
    assert run.returncode == 0, run.stderr
    table = run_frf(cli, path, "--inputs", "x1,x2", "--outputs", "y1,y2")
    sets = pyuff.UFF(str(out)).read_sets()
    assert [s["type"] for s in sets] == [58] * 6
    frfs, coherences = sets[:4], sets[4:]
    pairs = [(y, x) for y in ["y1", "y2"] for x in ["x1", "x2"]]
    node = {"x1": (11, 1), "x2": (2, 0), "y1": (3, 0), "y2": (22, -3)}
    # 58 writes 13 significant digits; 58b the doubles.
    rtol = 0 if binary else 5e-13
    for s, (y, x) in zip(frfs, pairs):
        assert s["func_type"] == 4 and s["id1"].strip() == f"{y}/{x}"
        assert (s["rsp_node"], s["rsp_dir"]) == node[y] and (s["ref_node"], s["ref_dir"]) == node[x]
        np.testing.assert_allclose(s["x"], table["frequency_hz"], rtol=1e-5)
        np.testing.assert_allclose(s["data"], h_of(table, y, x), rtol=rtol, atol=1e-300)
    for s, y in zip(coherences, ["y1", "y2"]):
        assert s["func_type"] == 6
        np.testing.assert_allclose(np.real(s["data"]), table[f"coherence_{y}"], rtol=rtol)


def test_spectral_info_lists_the_frfs_and_coherences(cli, data_file):
    import json

    path, _ = data_file
    out = cli.tmp_path / "frf.unv"
    run = cli.run("frf", path, "--inputs", "x1", "--outputs", "y1,y2", "--nperseg", NPERSEG,
                  "--with-coherence", "-o", out)
    assert run.returncode == 0, run.stderr
    run = cli.run("info", out, "--json")
    assert run.returncode == 0, run.stderr
    functions = json.loads(run.stdout)["functions"]
    assert [f["name"] for f in functions] == ["y1/x1", "y2/x1", "coherence_y1", "coherence_y2"]
    assert [f["function_type"] for f in functions] == [4, 4, 6, 6]
    assert all(f["values"] == NPERSEG // 2 + 1 for f in functions)
    assert functions[0]["abscissa_increment_hz"] == FS / NPERSEG
