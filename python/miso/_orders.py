"""Run-ups: the engine speed from a tacho (:func:`tacho_rpm`), the rpm map of ``spectral
rpm-map`` (:func:`rpm_map`) and the order tracking of ``spectral orders`` (:func:`orders`),
as pandas DataFrames with the command line's CSV columns."""

from __future__ import annotations

import math
import operator
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import NDArray

from . import _miso, _options
from ._core import FileSource, _path_key, _source


def tacho_rpm(
    x: Any, fs: float, pulses_per_rev: int, level: Optional[float] = None
) -> NDArray[np.float64]:
    """Speed in rpm at every sample of the tacho signal ``x`` sampled at ``fs`` Hz.

    Rising-edge crossings of ``level`` (by default halfway between the tacho's smallest and
    largest values) are placed by linear interpolation between samples; successive crossings
    give the mean speed between them, ``60 / (pulses_per_rev · Δt)``, at their midpoint, and
    the speed at each sample is interpolated linearly between midpoints (held before the
    first and after the last). As MATLAB's ``tachorpm`` with its default settings, without
    its smoothing.

    A constant tacho, fewer than two pulses or a non-finite sample is a
    :class:`miso.DataError`; ``pulses_per_rev`` below 1 or a bad ``fs`` an
    :class:`miso.OptionError`.
    """
    samples = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    if samples.ndim != 1:
        raise _miso.OptionError(f"x must be one-dimensional, got shape {samples.shape}")
    pulses = int(pulses_per_rev)
    if pulses < 1:
        raise _miso.OptionError(f"pulses_per_rev must be at least 1, got {pulses_per_rev}")
    return _miso.tacho_rpm(
        samples, float(fs), pulses, None if level is None else float(level)
    )


Key = Union[str, int]


def _speed(
    rpm: Optional[Key], tacho: Optional[Key], pulses_per_rev: Optional[int],
    tacho_level: Optional[float],
) -> Tuple[str, Optional[int], Optional[float]]:
    """The speed keywords as the extension takes them: ``(key, pulses, level)``."""
    if (rpm is None) == (tacho is None):
        raise _miso.OptionError("give the speed: rpm='CH', or tacho='CH' with pulses_per_rev=N")
    if rpm is not None:
        if pulses_per_rev is not None:
            raise _option_error(
                "pulses_per_rev", "pulses_per_rev is for a tacho (tacho=), not a speed channel (rpm=)"
            )
        if tacho_level is not None:
            raise _option_error(
                "tacho_level", "tacho_level is for a tacho (tacho=), not a speed channel (rpm=)"
            )
        return (_path_key(rpm), None, None)
    pulses = 1 if pulses_per_rev is None else operator.index(pulses_per_rev)
    if pulses < 1:
        raise _option_error("pulses_per_rev", f"pulses_per_rev must be at least 1, got {pulses_per_rev}")
    if tacho_level is not None and not math.isfinite(float(tacho_level)):
        raise _option_error("tacho_level", f"tacho_level must be a finite number, got {tacho_level}")
    return (_path_key(tacho), pulses, None if tacho_level is None else float(tacho_level))


def _option_error(option: str, message: str) -> Exception:
    """An :class:`miso.OptionError` about the keyword ``option``."""
    error = _miso.OptionError(message)
    error.option = option
    return error


def _bins(rpm_step: Any, rpm_range: Optional[Sequence[float]]) -> Tuple[float, Optional[Tuple[float, float]]]:
    """``rpm_step`` and ``rpm_range`` checked (as the extension checks them), before the data
    is touched."""
    step = float(rpm_step)
    if not (math.isfinite(step) and step > 0):
        raise _option_error("rpm_step", f"rpm_step must be a positive number of rpm, got {step}")
    if rpm_range is None:
        return step, None
    try:
        lo, hi = (float(v) for v in rpm_range)
    except (TypeError, ValueError):
        raise _option_error(
            "rpm_range", f"rpm_range expects (lo, hi) in rpm with lo <= hi, got {rpm_range!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise _option_error("rpm_range", f"rpm_range expects (lo, hi) in rpm with lo <= hi, got ({lo}, {hi})")
    return step, (lo, hi)


def _data(data: Any, fs: Optional[float], read_options: Dict[str, Any], function: str) -> Tuple[Any, ...]:
    """``data`` as the extension's run-ups take it: ``("file", path, read)`` or
    ``("table", columns, names, source, fs, stated_fs)``."""
    source = _source(data, fs, read_options.pop("names", None), read_options, function)
    if isinstance(source, FileSource):
        return ("file", source.path, source.read)
    return ("table", source.columns, source.names, source.source, source.fs, source.stated_fs)


def _frame(columns: List[Tuple[str, NDArray[Any]]]) -> Any:
    import pandas as pd

    return pd.DataFrame(dict(columns), copy=False)


def rpm_map(
    data: Any,
    *,
    inputs: Union[Key, Sequence[Key]],
    output: Key,
    rpm_step: float,
    rpm: Optional[Key] = None,
    tacho: Optional[Key] = None,
    pulses_per_rev: Optional[int] = None,
    tacho_level: Optional[float] = None,
    rpm_range: Optional[Sequence[float]] = None,
    domain: str = "time",
    samples_per_rev: int = 128,
    level: float = 0.95,
    fs: Optional[float] = None,
    nperseg: int = 4096,
    overlap: float = 0.5,
    noverlap: Optional[int] = None,
    nfft: Optional[int] = None,
    window: Any = "hann",
    detrend: str = "constant",
    scaling: str = "density",
    symmetric_window: bool = False,
    derive: Any = None,
    names: Optional[List[str]] = None,
    **read_options: Any,
) -> Any:
    """The MISO analysis of :func:`miso.coherence` per rpm bin of a run-up, as ``spectral
    rpm-map``: a DataFrame in long form, one row per (rpm bin, frequency), whose columns are
    the CSV's (``rpm, frequency_hz, averages, output_psd, ordinary_<X>…, partial_<X>…,
    multiple, significance_ordinary, significance_<X>…, significance_multiple, segments``;
    ``order`` instead of ``frequency_hz`` with ``domain="order"``).

    Each Welch segment goes to the bin of its mean speed: bins of width ``rpm_step`` rpm
    centred on its multiples (``rpm_range=(lo, hi)``: the bins whose centres lie in it,
    every one written; default: every bin a segment falls in). The speed is the channel
    ``rpm`` (in rpm), or the tacho ``tacho`` with ``pulses_per_rev`` pulses per revolution
    (rising-edge crossings of ``tacho_level``, by default halfway between its extremes; see
    :func:`tacho_rpm`). A bin with fewer segments than ``len(inputs) + 1`` has its averages
    and NaN elsewhere.

    ``domain="order"`` resamples the channels to ``samples_per_rev`` samples per revolution
    first (the Welch options then count angle samples). ``data``, the Welch options,
    ``derive``, ``names`` and ``read_options`` are those of :func:`miso.coherence`; a path
    is streamed in the time domain (memory does not grow with the record).

    A bad keyword is an :class:`miso.OptionError` (``pulses_per_rev`` or ``tacho_level``
    with ``rpm`` is one), raised before the data is converted; a missing channel a
    :class:`miso.ChannelError`, a constant tacho or a non-finite sample a
    :class:`miso.DataError`.
    """
    welch = _options.welch_args(
        nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window,
    )
    speed = _speed(rpm, tacho, pulses_per_rev, tacho_level)
    step, bins = _bins(rpm_step, rpm_range)
    confidence = float(level)
    if not 0 < confidence < 1:
        raise _option_error("level", f"level must be between 0 and 1, got {confidence}")
    if domain not in ("time", "order"):
        raise _option_error("domain", f"domain must be 'time' or 'order', got {domain!r}")
    spr = operator.index(samples_per_rev) if domain == "order" else None
    if spr is not None and spr < 4:
        raise _option_error("samples_per_rev", f"samples_per_rev must be at least 4, got {spr}")
    ins = [_path_key(k) for k in ([inputs] if isinstance(inputs, (str, int)) else inputs)]
    derived = _options.derive_pairs(derive)
    if names is not None:
        read_options["names"] = names
    # The keywords are checked above, before the data is converted (a DataFrame copied).
    raw = _data(data, fs, read_options, "rpm_map")
    _, columns = _miso.rpm_map(
        raw, welch, ins, _path_key(output), speed, step, bins, spr, confidence, derive=derived,
    )
    return _frame(columns)


def orders(
    data: Any,
    *,
    columns: Union[Key, Sequence[Key]],
    orders: Sequence[float] = (),
    rpm: Optional[Key] = None,
    tacho: Optional[Key] = None,
    pulses_per_rev: Optional[int] = None,
    tacho_level: Optional[float] = None,
    rpm_step: float = 50.0,
    rpm_range: Optional[Sequence[float]] = None,
    amplitude: str = "rms",
    spectrum: bool = False,
    samples_per_rev: int = 128,
    revolutions: int = 16,
    fs: Optional[float] = None,
    derive: Any = None,
    names: Optional[List[str]] = None,
    **read_options: Any,
) -> Any:
    """Computed order tracking of a run-up, as ``spectral orders``: a DataFrame whose
    columns are the CSV's.

    Each of ``columns`` is low-passed (zero-phase) and resampled to ``samples_per_rev``
    samples per revolution of the integrated speed (``rpm`` or ``tacho``, as in
    :func:`rpm_map`), cut into Hann-windowed blocks of ``revolutions`` revolutions
    overlapped by half; each block goes to the rpm bin (width ``rpm_step``, centred on its
    multiples) of its mean speed and a bin's amplitude is the power mean of its blocks'
    (``amplitude="rms"`` or ``"peak"``, in the column's unit). ``orders`` are read on the
    nearest line ``k / revolutions``.

    Returns one row per bin, ``rpm, <column>_order_<k>…, blocks`` (NaN for a bin without
    blocks; ``k`` written as the command line writes a number: ``2`` for 2.0, ``2.5``), or with ``spectrum=True`` one row per (bin, order
    line), ``rpm, order, <column>…, blocks``. ``data``, ``derive``, ``names`` and
    ``read_options`` are those of :func:`miso.coherence`; the record is read whole.
    """
    speed = _speed(rpm, tacho, pulses_per_rev, tacho_level)
    keys = [_path_key(k) for k in ([columns] if isinstance(columns, (str, int)) else columns)]
    ks = [float(k) for k in orders]
    step, bins = _bins(rpm_step, rpm_range)
    spr = operator.index(samples_per_rev)
    if not 4 <= spr <= 1 << 16:
        raise _option_error("samples_per_rev", f"samples_per_rev must be 4 to 65536, got {spr}")
    blocks = operator.index(revolutions)
    if not 1 <= blocks <= 1 << 16:
        raise _option_error("revolutions", f"revolutions must be 1 to 65536, got {blocks}")
    bad = [k for k in ks if not (math.isfinite(k) and k >= 0)]
    if bad:
        raise _option_error("orders", f"orders must be non-negative numbers, got {bad[0]}")
    if not ks and not spectrum:
        raise _option_error("orders", "orders: give at least one order (or spectrum=True)")
    if str(amplitude).strip().lower() not in ("rms", "peak"):
        raise _option_error("amplitude", f"amplitude must be 'rms' or 'peak', got {str(amplitude)!r}")
    welch = _options.welch_args(4096, 0.5, None, None, "hann", "constant", "density", False)
    derived = _options.derive_pairs(derive)
    if names is not None:
        read_options["names"] = names
    # The keywords are checked above, before the data is converted (a DataFrame copied).
    raw = _data(data, fs, read_options, "orders")
    _, table = _miso.orders(
        raw, welch, keys, speed, ks, step, bins, str(amplitude), spr, blocks, bool(spectrum),
        derive=derived,
    )
    return _frame(table)
