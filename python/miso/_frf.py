"""`frf`: system frequency responses H1, H2 and Hv of ``spectral frf``, as a :class:`FrfResult`."""

from __future__ import annotations

import os
import tempfile
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import NDArray

from . import _miso, _options
from ._core import FileSource, _path_key, _source

Keys = Union[str, int, Sequence[Union[str, int]]]


def _keys(keys: Keys) -> List[str]:
    if isinstance(keys, (str, int, np.integer)):
        keys = [keys]
    return [_path_key(k) for k in keys]


def frf(
    data: Any,
    inputs: Keys,
    outputs: Keys,
    estimator: str = "h1",
    fs: Optional[float] = None,
    nperseg: int = 4096,
    overlap: float = 0.5,
    noverlap: Optional[int] = None,
    nfft: Optional[int] = None,
    window: Any = "hann",
    detrend: str = "constant",
    level: float = 0.95,
    names: Optional[List[str]] = None,
    scaling: str = "density",
    symmetric_window: bool = False,
    derive: Any = None,
    non_finite: str = "error",
    **read_options: Any,
) -> FrfResult:
    """System frequency responses of ``outputs`` to ``inputs``, as ``spectral frf``.

    ``estimator`` is ``"h1"`` (``H = G_xx⁻¹·G_xy``: noise on the outputs), ``"h2"`` (noise
    on the inputs; with several inputs, at least as many outputs) or ``"hv"`` (total least
    squares: noise on both), as MATLAB's ``tfestimate``. ``data``, the Welch options,
    ``derive``, ``non_finite`` and ``read_options`` are those of :func:`miso.coherence`; ``level`` is the
    confidence level of the ``|H|`` bounds.

    Returns a :class:`FrfResult`: ``to_pandas()`` has the CSV's columns with each FRF as one
    complex column ``"<Y>/<X>"``, ``to_uff(path)`` writes Universal File dataset 58.
    """
    welch = _options.welch_args(
        nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window,
        non_finite,
    )
    derived = _options.derive_pairs(derive)
    ins, outs = _keys(inputs), _keys(outputs)
    source = _source(data, fs, names, read_options, "frf")
    if isinstance(source, FileSource):
        raw = _miso.frf_file(
            source.path, source.read, welch, ins, outs, str(estimator), float(level),
            derive=derived,
        )
    else:
        raw = _miso.frf_table(
            source.columns, source.names, source.source, source.fs, welch, ins, outs,
            str(estimator), float(level), derive=derived, stated_fs=source.stated_fs,
        )
    return FrfResult(raw)


class FrfResult:
    """The frequency responses of one pass over the data.

    Attributes
    ----------
    inputs, outputs : list of str
        The names, in the order given.
    frequency_hz : ndarray
        Bin frequencies.
    h : dict of complex ndarray
        ``h[(output, input)]``: the FRF.
    magnitude_random_error, phase_sd_rad, magnitude_lower, magnitude_upper : dict of ndarray
        Keyed as ``h``: the normalised random error of ``|H|``, the standard deviation of
        its phase (radians) and the bounds of ``|H|`` at ``level``.
    coherence : dict of ndarray
        Per output: the ordinary (one input) or multiple coherence.
    estimator, source : str
    segments : int
    averages, level : float
        Equivalent independent averages ``n_d`` and the bounds' confidence level.
    warnings : list of str
    singular_input_bins, singular_estimator_bins, zero_output_bins : int
        Bins where the FRFs (or the coherence) are NaN, and why.
    """

    def __init__(self, raw: Any) -> None:
        self._raw = raw
        self.inputs: List[str] = list(raw.inputs)
        self.outputs: List[str] = list(raw.outputs)
        info = raw.info()
        self.source: str = info["source"]
        self.estimator: str = info["estimator"]
        self.segments: int = info["segments"]
        self.averages: float = info["averages"]
        self.level: float = info["level"]
        self.warnings: List[str] = list(info["warnings"])
        self.singular_input_bins: int = info["singular_input_bins"]
        self.singular_estimator_bins: int = info["singular_estimator_bins"]
        self.zero_output_bins: int = info["zero_output_bins"]
        self._columns: List[Tuple[str, NDArray[Any]]] = raw.columns()
        table = dict(self._columns)
        self.frequency_hz: NDArray[Any] = table["frequency_hz"]
        pairs = [(y, x) for y in self.outputs for x in self.inputs]
        self.h: Dict[Tuple[str, str], NDArray[Any]] = {
            (y, x): table[f"{y}/{x}_re"] + 1j * table[f"{y}/{x}_im"] for y, x in pairs
        }
        self.magnitude_random_error = {p: table[f"{p[0]}/{p[1]}_magnitude_random_error"] for p in pairs}
        self.phase_sd_rad = {p: table[f"{p[0]}/{p[1]}_phase_sd_rad"] for p in pairs}
        self.magnitude_lower = {p: table[f"{p[0]}/{p[1]}_magnitude_lower"] for p in pairs}
        self.magnitude_upper = {p: table[f"{p[0]}/{p[1]}_magnitude_upper"] for p in pairs}
        self.coherence: Dict[str, NDArray[Any]] = {
            y: table[f"coherence_{y}"] for y in self.outputs
        }

    def columns(self) -> List[Tuple[str, NDArray[Any]]]:
        """``[(name, array)]``: the CSV's columns (``_re`` and ``_im`` apart), in its order."""
        return list(self._columns)

    def to_pandas(self) -> Any:
        """The table as a DataFrame: the CSV of ``spectral frf`` with each FRF's ``_re`` and
        ``_im`` columns as one complex column ``"<Y>/<X>"`` in their place."""
        import pandas as pd

        # By the FRFs' own keys, not by parsing names: a channel's name may hold "/" or end
        # in "_re".
        real = {f"{y}/{x}_re": (y, x) for y, x in self.h}
        imaginary = {f"{y}/{x}_im" for y, x in self.h}
        out: Dict[str, NDArray[Any]] = {}
        for name, values in self._columns:
            if name in real:
                y, x = real[name]
                out[f"{y}/{x}"] = self.h[(y, x)]
            elif name not in imaginary:
                out[name] = values
        return pd.DataFrame(out, copy=False)

    def to_uff(
        self,
        path: Any,
        binary: bool = False,
        with_coherence: bool = False,
        nodes: Optional[Dict[str, Tuple[int, Union[int, str]]]] = None,
    ) -> None:
        """Write Universal File dataset 58 (58b with ``binary``): one dataset per (output,
        input), function type 4, then with ``with_coherence`` the coherence of each output
        (function type 6), as ``spectral frf -o FILE.uff``. ``nodes`` maps a channel's name
        to ``(node, direction)``, the direction ``-6..6`` or ``"+X"``, ``"-Z"``, ``"RX"``…
        (by default a channel is node ``position + 1``, direction 0). The file is replaced
        atomically.
        """
        entries = [
            (str(name), int(node), _direction(direction))
            for name, (node, direction) in (nodes or {}).items()
        ]
        data = self._raw.uff_bytes(bool(binary), bool(with_coherence), entries)
        target = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(target))
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=".miso-", suffix=".uff")
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(data)
            os.replace(temporary, target)
        except BaseException:
            if os.path.exists(temporary):
                os.unlink(temporary)
            raise

    def __repr__(self) -> str:
        return (
            f"<FrfResult {self.source}: {self.estimator.upper()} of {self.outputs} to "
            f"{self.inputs}, {len(self.frequency_hz)} bins, n_d {self.averages:.1f}>"
        )


_AXES = {"X": 1, "Y": 2, "Z": 3, "RX": 4, "RY": 5, "RZ": 6}


def _direction(direction: Union[int, str]) -> int:
    """A UFF direction code from ``-6..6`` or ``"+X"``, ``"-Z"``, ``"RY"``…"""
    if isinstance(direction, (int, np.integer)) and not isinstance(direction, bool):
        return int(direction)
    text = str(direction).strip().upper()
    sign = -1 if text.startswith("-") else 1
    axis = text.lstrip("+-")
    if axis not in _AXES:
        raise _miso.OptionError(f"nodes: direction {direction!r} is not -6..6, X, Y, Z, RX, RY or RZ")
    return sign * _AXES[axis]
