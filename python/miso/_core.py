"""The public functions and classes of `miso` (re-exported by the package)."""

from __future__ import annotations

import os
from typing import Any, Dict, List, NamedTuple, Optional, Tuple, Union

import numpy as np
from numpy.typing import NDArray

from . import _miso, _options
from ._miso import ChannelError, DataError, OptionError
from ._result import CoherenceResult


def spectral_matrix(
    x: Any,
    fs: float,
    nperseg: int = 4096,
    noverlap: Optional[int] = None,
    nfft: Optional[int] = None,
    window: Any = "hann",
    detrend: str = "constant",
    scaling: str = "density",
    symmetric_window: bool = False,
) -> Tuple[NDArray[Any], NDArray[Any]]:
    """The Welch cross-spectral matrix of the columns of ``x``.

    ``x`` has shape ``(n_samples, n_channels)`` (any memory order; converted to float64).
    Returns ``(f, G)``: the bin frequencies and a complex128 array of shape
    ``(bins, n_channels, n_channels)`` with ``G[k, i, j]`` equal to
    ``scipy.signal.csd(x[:, i], x[:, j], fs=fs, nperseg=nperseg, noverlap=noverlap,
    nfft=nfft, window=window, detrend=detrend, scaling=scaling)[1][k]``
    (``detrend="none"`` is scipy's ``detrend=False``). ``noverlap`` defaults to
    ``nperseg // 2``. Windows: ``hann``, ``hamming``, ``blackman``, ``boxcar``, ``flattop``,
    ``("tukey", alpha)`` and ``("kaiser", beta)`` (also spelled ``"tukey:0.25"``);
    ``symmetric_window=True`` is scipy's ``fftbins=False``.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise OptionError(f"x must have shape (n_samples, n_channels), got shape {x.shape}")
    welch = _options.welch_args(
        nperseg, None, noverlap, nfft, window, detrend, scaling, symmetric_window
    )
    return _miso.spectral_matrix(x, float(fs), welch)


def _channel_key(key):
    """A channel as the library takes it: an int (a 0-based position) or a str (a name,
    or a 1-based number)."""
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        return int(key)
    return str(key)


def _float_column(source, name, values):
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"{source}: column '{name}' is not numeric") from None
    if array.ndim != 1:
        raise DataError(f"{source}: column '{name}' is not one-dimensional (shape {array.shape})")
    return np.ascontiguousarray(array)


def _table(data, names):
    """``(source, names, columns)`` of in-memory data: a DataFrame, a dict of 1-D arrays,
    a Recording, or a 2-D array (columns named by ``names``, else ``ch1…chN``)."""
    if isinstance(data, Recording):
        columns = list(data._columns)
        labels = list(data.names)
        if data.time is not None:
            columns.insert(0, data.time)
            labels.insert(0, data.time_name)
        return data.source, labels, columns, data.fs
    if hasattr(data, "columns") and hasattr(data, "iloc"):
        source = "<DataFrame>"
        labels = [str(c) for c in data.columns]
        if len(set(labels)) != len(labels):
            raise ChannelError(f"{source}: column names are not unique: {', '.join(labels)}")
        columns = [_float_column(source, label, data.iloc[:, i]) for i, label in enumerate(labels)]
        return source, labels, columns, None
    if isinstance(data, dict):
        source = "<dict>"
        labels = [str(k) for k in data]
        columns = [_float_column(source, label, v) for label, v in zip(labels, data.values())]
        return source, labels, columns, None
    array = np.asarray(data, dtype=np.float64)
    source = "<array>"
    if array.ndim != 2:
        raise OptionError(
            f"{source}: data must be a path, a DataFrame, a dict of 1-D arrays or a 2-D array "
            f"of shape (n_samples, n_channels); got shape {array.shape}"
        )
    if names is None:
        labels = [f"ch{c + 1}" for c in range(array.shape[1])]
    else:
        labels = [str(n) for n in names]
        if len(labels) != array.shape[1]:
            raise OptionError(
                f"{source}: names gives {len(labels)} names but the array has "
                f"{array.shape[1]} columns"
            )
    if array.flags.f_contiguous:
        columns: Any = [array[:, c] for c in range(array.shape[1])]  # contiguous views
    else:
        # Row-major frames, read in place by the analysis (any other layout copied into
        # C order first).
        columns = np.ascontiguousarray(array)
    return source, labels, columns, None


class FileSource(NamedTuple):
    """A file, as the extension takes it (a path, or ``(name, bytes)`` of a file object),
    with the reading options."""

    path: Union[str, Tuple[str, bytes]]
    read: Dict[str, Any]


class TableSource(NamedTuple):
    """In-memory columns: their names, the given rate and the rate a Recording stated."""

    source: str
    names: List[str]
    columns: List[Any]
    fs: Optional[float]
    stated_fs: Optional[float]


def _source(
    data: Any,
    fs: Optional[float],
    names: Optional[List[str]],
    read_options: Dict[str, Any],
    function: str,
) -> Union[FileSource, TableSource]:
    """What ``data`` is, as the analysis functions take it: a file (``names`` and
    ``read_options`` are its reading options) or in-memory columns (which take none)."""
    if _options.is_path(data):
        if names is not None:
            read_options["names"] = names
        read = _options.read_args(fs, read_options, function)
        return FileSource(_options.file_arg(data), read)
    if read_options:
        raise TypeError(
            f"{function}() got reading option(s) {', '.join(sorted(read_options))} "
            "for data that is not a file"
        )
    source, labels, columns, stated = _table(data, names)
    return TableSource(source, labels, columns, None if fs is None else float(fs), stated)


def coherence(
    data: Any,
    fs: Optional[float] = None,
    inputs: Any = None,
    output: Any = None,
    nperseg: int = 4096,
    overlap: float = 0.5,
    noverlap: Optional[int] = None,
    nfft: Optional[int] = None,
    window: Any = "hann",
    detrend: str = "constant",
    level: float = 0.95,
    band: Any = None,
    names: Optional[List[str]] = None,
    scaling: str = "density",
    symmetric_window: bool = False,
    derive: Any = None,
    non_finite: str = "error",
    **read_options: Any,
) -> CoherenceResult:
    """Ordinary, partial and multiple coherence of an output with ordered inputs.

    What ``spectral coherence`` computes, with its defaults and checks.

    ``data`` is a path (str or PathLike) to any file the command line reads, an open
    binary file object holding one (``io.BytesIO``, ``open(path, "rb")``: read from where
    it is to its end, its format from ``format`` or its ``name``'s extension, else CSV), a pandas
    DataFrame (column names are channel names), a dict of 1-D arrays, a 2-D array of shape
    ``(n_samples, n_channels)`` with ``names=``, or a :class:`Recording`. A column named
    ``time_s``, ``time`` or ``t`` is the time column: it gives ``fs`` (uniform to 0.1 %) and
    is not analysed. Otherwise give ``fs``; given both, they must agree to 0.1 %.

    ``output`` defaults to the last column other than the time column, ``inputs`` to all the
    others in order; their order is the conditioning order. Columns are given by name, by
    0-based position (int), or by 1-based number in a string (as on the command line).

    ``overlap`` is a fraction of ``nperseg`` (``noverlap = floor(overlap * nperseg)``);
    ``noverlap`` in samples overrides it. ``level`` is the confidence level of the
    intervals; ``band`` (``"LO:HI"`` or ``(lo, hi)`` in Hz) the band of
    :meth:`CoherenceResult.summary`.

    For a path, the file is streamed in Rust exactly as the command line streams it
    (constant memory); ``read_options`` are the command line's input-format flags:
    ``format`` (csv, wav, f32, f64, tdms, mdf4, uff, mat), ``channels``, ``names`` (also the
    ``names`` argument), ``delimiter``, ``skip_rows``, ``header_rows``, ``comment``,
    ``decimal``, ``resample`` and ``allow_truncated``. A path may also be a state file of ``spectral
    accumulate`` (or :func:`miso.fleet.accumulate`): its sums are analysed as the recording's,
    with the state's Welch settings.

    ``derive`` adds derived channels, computed while the data streams and usable as inputs
    or output: a dict ``{name: expression}`` or a list of ``"NAME=EXPR"`` strings, in the
    expression language of ``spectral coherence --derive`` (``diff(x)``, ``integral(x)``,
    ``x^2``, ``lag(x, 3)``...), e.g. ``derive={"v": "diff(x)"}``.

    ``non_finite`` is ``"error"`` (a NaN or infinite sample is a :class:`DataError`) or
    ``"drop-segments"``: the Welch segments that hold one are left out (``warnings`` says
    how many; ``segments`` and ``averages`` count those kept), as ``--non-finite``.

    Raises a subclass of :class:`MisoError` for the kind of bad input, with the file and the
    position as attributes.
    """
    welch = _options.welch_args(
        nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window,
        non_finite,
    )
    level = float(level)
    _options.parse_band(band, float("inf"))
    derived = _options.derive_pairs(derive)
    keys = None
    if inputs is not None:
        if isinstance(inputs, (str, int, np.integer)):
            inputs = [inputs]
        keys = [_path_key(k) for k in inputs]
    out = None if output is None else _path_key(output)
    source = _source(data, fs, names, read_options, "coherence")
    if isinstance(source, FileSource):
        read = source.read
        info, analysis = _miso.stream_coherence(
            source.path, read, welch, keys, out, level, derive=derived
        )
        names = info["names"]
        return CoherenceResult(
            analysis,
            names[:-1],
            names[-1],
            info["source"],
            band,
            info["warnings"],
            info["left_out"],
        )
    chosen, analysis, warnings = _miso.analyse_table(
        source.columns,
        source.names,
        source.source,
        source.fs,
        welch,
        level,
        keys,
        out,
        derive=derived,
        stated_fs=source.stated_fs,
    )
    return CoherenceResult(analysis, chosen[:-1], chosen[-1], source.source, band, warnings)


def _path_key(key):
    """A column key for a file: a name, or a 0-based int turned into the 1-based number the
    command line takes."""
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        if key < 0:
            raise ChannelError(f"column index {key} does not exist")
        return str(int(key) + 1)
    return str(key)


class Recording:
    """A file read whole into memory (unlike :func:`coherence` on a path, which streams).

    Attributes: ``source``, ``format``, ``names`` and ``units`` of the data channels (units
    from the rig formats; empty where the format has none), ``fs`` (from the time column, the
    file, or the ``fs`` given; ``None`` if unknown), ``time`` and ``time_name`` (a CSV's time
    column, else ``None``), ``warnings``.
    """

    def __init__(self, read):
        self.source = read["source"]
        self.format = read["format"]
        self.names = list(read["names"])
        self.units = list(read["units"])
        self.fs = read["fs"]
        self.time = read["time"]
        self.time_name = read["time_name"]
        self.warnings = list(read["warnings"])
        self._columns = list(read["columns"])

    def __len__(self):
        return len(self._columns[0]) if self._columns else 0

    @property
    def n_samples(self) -> int:
        return len(self)

    def column(self, name: str) -> NDArray[Any]:
        """One channel's samples (no copy)."""
        return self._columns[self.names.index(name)]

    def to_numpy(self) -> NDArray[Any]:
        """The data channels as a float64 array of shape ``(n_samples, n_channels)``."""
        if not self._columns:
            return np.empty((0, 0))
        return np.stack(self._columns, axis=1)

    def to_pandas(self) -> Any:
        """A DataFrame: the time column first (if the file has one), then the channels."""
        import pandas as pd

        data = {}
        if self.time is not None:
            data[self.time_name] = self.time
        for name, values in zip(self.names, self._columns):
            data[name] = values
        return pd.DataFrame(data, copy=False)

    def __repr__(self):
        return (
            f"<Recording {self.source} ({self.format}): {len(self.names)} channels, "
            f"{len(self)} samples, fs {self.fs} Hz>"
        )


def read(path: Any, fs: Optional[float] = None, **options: Any) -> Recording:
    """Read a whole file into memory as a :class:`Recording` (every format
    :func:`coherence` reads; same reading options). The samples are held in memory, so
    this suits files that fit in it; :func:`coherence` on the path streams instead."""
    args = _options.read_args(fs, options, "read")
    return Recording(_miso.read_file(_options.file_arg(path), args))


class Accumulator:
    """Welch sums of ``channels`` channels, fed block by block.

    ``push`` takes blocks of shape ``(rows, channels)`` of any size and memory order: the
    result is the same to the bit whatever the blocking. ``merge`` adds the estimate of
    another record (its own segments; the segment-weighted mean). An accumulator pickles
    (``WelchState`` bytes) and continues after unpickling to the same bits; ``to_bytes`` /
    ``from_bytes`` read and write the raw ``WelchState::to_bytes`` form. Channels are named
    by ``names`` (else ``ch1…chN``).
    """

    def __init__(
        self,
        fs: float,
        channels: int,
        nperseg: int = 4096,
        noverlap: Optional[int] = None,
        nfft: Optional[int] = None,
        window: Any = "hann",
        detrend: str = "constant",
        scaling: str = "density",
        symmetric_window: bool = False,
        names: Optional[List[str]] = None,
        overlap: Optional[float] = None,
    ) -> None:
        welch = _options.welch_args(
            nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window
        )
        channels = _options.count("channels", channels, optional=False)
        self._raw = _miso.Accumulator(float(fs), channels, welch)
        self.names = self._check_names(names)

    def _check_names(self, names):
        if names is None:
            return None
        names = [str(n) for n in names]
        if len(names) != self._raw.channels:
            raise OptionError(
                f"names gives {len(names)} names but the accumulator has "
                f"{self._raw.channels} channels"
            )
        if len(set(names)) != len(names):
            raise OptionError(f"names are not unique: {', '.join(names)}")
        return names

    @classmethod
    def _wrap(cls, raw, names=None):
        self = cls.__new__(cls)
        self._raw = raw
        self.names = self._check_names(names)
        return self

    @classmethod
    def from_bytes(cls, data: bytes, names: Optional[List[str]] = None) -> Accumulator:
        """An accumulator from ``WelchState::to_bytes`` bytes (as ``to_bytes`` writes)."""
        return cls._wrap(_miso.Accumulator.from_bytes(bytes(data)), names)

    def to_bytes(self) -> bytes:
        """The state as ``WelchState::to_bytes`` writes it."""
        return self._raw.to_bytes()

    def __getstate__(self):
        return {"state": self._raw.to_bytes(), "names": self.names}

    def __setstate__(self, state):
        self._raw = _miso.Accumulator.from_bytes(state["state"])
        self.names = state["names"]

    def copy(self) -> Accumulator:
        """An independent copy."""
        return Accumulator._wrap(self._raw.copy(), self.names)

    def push(self, block: Any) -> None:
        """Add the next rows: an array of shape ``(rows, channels)`` (1-D for one channel)."""
        block = np.asarray(block, dtype=np.float64)
        if block.ndim == 1 and self._raw.channels == 1:
            block = block.reshape(-1, 1)
        if block.ndim != 2:
            raise OptionError(
                f"a block must have shape (rows, {self._raw.channels}), got shape {block.shape}"
            )
        self._raw.push(block)
        return self

    def merge(self, other: Accumulator) -> None:
        """Add the estimate of another record (``other`` is left unchanged). Settings that
        differ are a :class:`ChannelError`."""
        if not isinstance(other, Accumulator):
            raise TypeError(f"merge() takes an Accumulator, got {type(other).__name__}")
        if other is self:
            other = self.copy()
        if self.names is not None and other.names is not None and self.names != other.names:
            raise ChannelError(
                f"channel names differ: {', '.join(self.names)} here, "
                f"{', '.join(other.names)} in the other estimate"
            )
        self._raw.merge(other._raw)
        if self.names is None:
            self.names = other.names
        return self

    def spectral_matrix(self) -> Tuple[NDArray[Any], NDArray[Any]]:
        """``(f, G)`` of what was pushed so far, as :func:`spectral_matrix` returns it."""
        return self._raw.spectral_matrix()

    def _labels(self, names):
        names = self._check_names(names) if names is not None else self.names
        return names or [f"ch{c + 1}" for c in range(self._raw.channels)]

    def coherence(
        self,
        inputs: Any = None,
        output: Any = None,
        names: Optional[List[str]] = None,
        level: float = 0.95,
        band: Any = None,
    ) -> CoherenceResult:
        """Condition ``output`` on ``inputs`` (channel indices, or names once known; the
        defaults: the last channel, and all the others in order) → :class:`CoherenceResult`.
        """
        labels = self._labels(names)
        _options.parse_band(band, float("inf"))
        source = "<accumulator>"
        if isinstance(inputs, (str, int, np.integer)):
            inputs = [inputs]
        ins, out = self._raw.choose(
            labels,
            None if inputs is None else [_channel_key(k) for k in inputs],
            None if output is None else _channel_key(output),
            source,
        )
        analysis = self._raw.analyse(ins, out, [labels[c] for c in ins], float(level))
        return CoherenceResult(analysis, [labels[c] for c in ins], labels[out], source, band)

    @property
    def channels(self) -> int:
        return self._raw.channels

    @property
    def segments(self) -> int:
        """Segments the estimate averages if finished now."""
        return self._raw.segments

    @property
    def samples(self) -> int:
        """Samples per channel pushed (over every record merged in)."""
        return self._raw.samples

    @property
    def settings(self) -> Dict[str, Any]:
        return self._raw.settings

    @property
    def fs(self) -> float:
        return self._raw.settings["fs"]

    def __repr__(self):
        s = self._raw.settings
        return (
            f"<Accumulator {self.channels} channels, fs {s['fs']} Hz, nperseg {s['nperseg']}, "
            f"{self.samples} samples>"
        )
