"""Argument checking shared by the public functions: Welch options, reading options, bands."""

import math
import operator
import os
import sys

from ._miso import OptionError

#: The reading options of ``records::OpenOptions`` (the command line's input-format flags).
READ_OPTIONS = (
    "format",
    "channels",
    "names",
    "delimiter",
    "skip_rows",
    "header_rows",
    "comment",
    "decimal",
    "resample",
    "allow_truncated",
)

#: Names of a time column, in order of preference (as for a CSV on the command line).
TIME_COLUMNS = ("time_s", "time", "t")


def count(name, value, optional=True):
    """A non-negative integer option (``None`` allowed when ``optional``)."""
    if value is None and optional:
        return None
    try:
        value = operator.index(value)
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {value!r}") from None
    if value < 0:
        raise OptionError(f"{name} must be a non-negative integer, got {value}")
    return value


def window_name(window):
    """``"hann"``, ``("tukey", 0.25)`` or ``("kaiser", 8)`` as the Rust parser reads it."""
    if isinstance(window, str):
        return window
    if isinstance(window, (tuple, list)) and window and isinstance(window[0], str):
        if len(window) == 1:
            return window[0]
        if len(window) == 2:
            try:
                parameter = float(window[1])
            except (TypeError, ValueError):
                raise OptionError(
                    f"--window: window {window[0]}: parameter '{window[1]}' is not a number"
                ) from None
            return f"{window[0]}:{parameter!r}"
    raise OptionError(
        f"window must be a name such as 'hann' or a tuple such as ('tukey', 0.25), got {window!r}"
    )


def detrend_name(detrend):
    """scipy's spellings: ``"constant"``, ``"linear"``, or ``False``/``None``/``"none"``."""
    if detrend is False or detrend is None:
        return "none"
    if isinstance(detrend, str):
        return detrend
    raise OptionError(
        f"invalid value '{detrend!r}' for '--detrend' [possible values: none, constant, linear]"
    )


def welch_args(nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window,
               non_finite="error"):
    """The dict the extension's ``WelchArgs`` reads."""
    nperseg = count("nperseg", nperseg, optional=False)
    if overlap is not None:
        overlap = float(overlap)
    if not isinstance(scaling, str):
        raise OptionError(
            f"invalid value '{scaling!r}' for '--scaling' [possible values: density, spectrum]"
        )
    return {
        "nperseg": nperseg,
        "overlap": overlap,
        "noverlap": count("noverlap", noverlap),
        "nfft": count("nfft", nfft),
        "window": window_name(window),
        "symmetric_window": bool(symmetric_window),
        "detrend": detrend_name(detrend),
        "scaling": scaling,
        "non_finite": str(non_finite),
    }


def read_args(fs, options, function):
    """The dict the extension's ``ReadArgs`` reads; unknown options are a TypeError."""
    unknown = sorted(set(options) - set(READ_OPTIONS))
    if unknown:
        raise TypeError(
            f"{function}() got unexpected keyword argument(s) {', '.join(unknown)} "
            f"(reading options: {', '.join(READ_OPTIONS)})"
        )
    args = {key: options.get(key) for key in READ_OPTIONS}
    args["allow_truncated"] = bool(args["allow_truncated"])
    args["fs"] = None if fs is None else float(fs)
    for key in ("channels", "skip_rows", "header_rows"):
        args[key] = count(key, args[key])
    if args["resample"] is not None:
        args["resample"] = float(args["resample"])
    if isinstance(args["names"], str):
        args["names"] = [name.strip() for name in args["names"].split(",")]
    elif args["names"] is not None:
        args["names"] = [str(name) for name in args["names"]]
    return args


def is_path(data):
    """Whether ``data`` is a file: a path (str, bytes or PathLike) or a file object."""
    return isinstance(data, (str, bytes, os.PathLike)) or is_file_object(data)


def is_file_object(data):
    """Whether ``data`` is an open file object (``io.BytesIO``, ``open(path, "rb")``...)."""
    return callable(getattr(data, "read", None)) and not isinstance(data, type)


def file_arg(data):
    """What the extension's file argument takes: a path as ``str``, or for a file object
    ``(name, bytes)``: what it reads from where it is to its end (text as UTF-8), named by
    its ``name`` where it has one (the format then told by the extension, as for a path),
    else ``<bytes>``."""
    if not is_file_object(data):
        return os.fsdecode(data)
    content = data.read()
    if isinstance(content, str):
        content = content.encode("utf-8")
    elif not isinstance(content, bytes):
        content = bytes(content)
    name = getattr(data, "name", None)
    name = os.fsdecode(name) if isinstance(name, (str, bytes, os.PathLike)) else "<bytes>"
    return (name, content)


def parse_band(band, fs):
    """The summary band ``(lo, hi)`` in Hz, as ``--band LO:HI`` (default: above DC).

    ``band`` is ``None``, ``"LO:HI"`` (either side may be empty) or a pair (either may be
    ``None``).
    """
    nyquist = fs / 2.0
    if band is None:
        return (sys.float_info.min, nyquist)
    if isinstance(band, str):
        text = band
        if ":" not in text:
            raise OptionError(f"--band '{text}': expected LO:HI in Hz, e.g. 10:500")
        parts = text.split(":", 1)
    else:
        try:
            parts = list(band)
        except TypeError:
            raise OptionError(f"band must be 'LO:HI' or a pair (lo, hi), got {band!r}") from None
        if len(parts) != 2:
            raise OptionError(f"band must be 'LO:HI' or a pair (lo, hi), got {band!r}")
        text = ":".join("" if p is None else str(p) for p in parts)

    def side(value, default):
        if value is None or (isinstance(value, str) and not value.strip()):
            return default
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise OptionError(f"--band '{text}': '{value}' is not a number") from None
        if not math.isfinite(number) or number < 0.0:
            raise OptionError(f"--band '{text}': {value} is not a frequency in Hz")
        return number

    lo, hi = side(parts[0], 0.0), side(parts[1], nyquist)
    if lo > hi:
        raise OptionError(f"--band '{text}': LO is above HI")
    return (lo, hi)


def derive_pairs(derive):
    """Derived channels as ``(name, expression)`` pairs: from a dict ``{name: expression}``,
    or a list of ``"NAME=EXPR"`` definitions, each passed whole as ``("", definition)``
    (``None``: none)."""
    if derive is None:
        return []
    if isinstance(derive, dict):
        return [(str(name), str(expression)) for name, expression in derive.items()]
    if isinstance(derive, str):
        derive = [derive]
    return [("", str(definition)) for definition in derive]
