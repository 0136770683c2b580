"""miso: which of several correlated excitations drives a response, and at which frequency.

Welch cross-spectral matrices (bit for bit ``scipy.signal.csd``), ordered conditioning of
multiple inputs and one output (MISO: ordinary, partial and multiple coherence) and their
statistics, computed by the same Rust code as the ``spectral`` command line, which also
reads the recordings (CSV, WAV, raw, TDMS, MDF 4, UFF 58, MAT).

* :func:`spectral_matrix` -- ``(f, G)`` of an array's columns.
* :func:`coherence` -- the analysis of ``spectral coherence`` on a file, a DataFrame, a dict
  of arrays or an array; a :class:`CoherenceResult` (``to_pandas()`` is the CLI's CSV).
* :func:`frf` -- system frequency responses H1, H2, Hv (``spectral frf``); a
  :class:`FrfResult` (``to_pandas()``, ``to_uff(path)``).
* :func:`read` -- a whole file in memory as a :class:`Recording`.
* :func:`tacho_rpm` -- engine speed from a once-per-revolution (or N-per-rev) tacho.
* :func:`rpm_map` -- the MISO analysis per rpm bin of a run-up (``spectral rpm-map``), and
  :func:`orders` -- order cuts and order spectra (``spectral orders``): pandas DataFrames
  with the command line's CSV columns.
* :class:`Accumulator` -- streaming Welch sums: push blocks, merge, pickle.
* :mod:`miso.fleet` -- many files, merged, optionally on a Dask cluster.

Every bad input raises a subclass of :class:`MisoError` (a ``ValueError``) for its kind:

* :class:`FormatError` -- a malformed or unsupported file; :class:`TruncatedError` (a
  ``FormatError``) for one that ends inside a block.
* :class:`ChannelError` -- a channel (column) that does not exist, is named twice, or is the
  time column.
* :class:`OptionError` -- an option's value is wrong, does not fit the file, or is needed
  (``.option`` names the keyword: ``pass fs=…``).
* :class:`DataError` -- samples that are not finite, or too few for the Welch settings.
* :class:`FileError` (an ``OSError``) -- the file cannot be opened or read;
  :class:`MissingFileError` (a ``FileNotFoundError``) when it does not exist.
* :class:`InternalError` -- a fault of miso itself.

The message is the command line's one line ``file:line: what``, and the position is in the
attributes ``path``, ``line``, ``column`` (1-based), ``offset`` (byte), ``channel`` (name),
``sample`` (0-based) and ``option`` -- ``None`` where unknown or not applicable.
"""

from ._miso import (
    STATE_FORMAT_VERSION,
    STATE_MAGIC,
    ChannelError,
    DataError,
    FileError,
    FormatError,
    InternalError,
    MisoError,
    MissingFileError,
    OptionError,
    TruncatedError,
)
from ._core import Accumulator, Recording, coherence, read, spectral_matrix
from ._result import CoherenceResult
from ._frf import FrfResult, frf
from ._orders import orders, rpm_map, tacho_rpm
from . import fleet

__all__ = [
    "Accumulator",
    "ChannelError",
    "CoherenceResult",
    "DataError",
    "FileError",
    "FormatError",
    "FrfResult",
    "InternalError",
    "MisoError",
    "MissingFileError",
    "OptionError",
    "Recording",
    "STATE_FORMAT_VERSION",
    "STATE_MAGIC",
    "TruncatedError",
    "coherence",
    "fleet",
    "frf",
    "orders",
    "read",
    "rpm_map",
    "spectral_matrix",
    "tacho_rpm",
]
