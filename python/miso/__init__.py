"""miso: which of several correlated excitations drives a response, and at which frequency.

Welch cross-spectral matrices (bit for bit ``scipy.signal.csd``), ordered conditioning of
multiple inputs and one output (MISO: ordinary, partial and multiple coherence) and their
statistics, computed by the same Rust code as the ``spectral`` command line, which also
reads the recordings (CSV, WAV, raw, TDMS, MDF 4, UFF 58, MAT).

* :func:`spectral_matrix` -- ``(f, G)`` of an array's columns.
* :func:`coherence` -- the analysis of ``spectral coherence`` on a file, a DataFrame, a dict
  of arrays or an array; a :class:`CoherenceResult` (``to_pandas()`` is the CLI's CSV).
* :func:`read` -- a whole file in memory as a :class:`Recording`.
* :class:`Accumulator` -- streaming Welch sums: push blocks, merge, pickle.
* :mod:`miso.fleet` -- many files, merged, optionally on a Dask cluster.

Every bad input raises :class:`MisoError` (a ``ValueError``) with the message the command
line prints for the same mistake (options named as its flags: ``--fs``, ``--nperseg``...).
"""

from ._miso import STATE_FORMAT_VERSION, STATE_MAGIC, MisoError
from ._core import Accumulator, Recording, coherence, read, spectral_matrix
from ._result import CoherenceResult
from . import fleet

__all__ = [
    "Accumulator",
    "CoherenceResult",
    "MisoError",
    "Recording",
    "STATE_FORMAT_VERSION",
    "STATE_MAGIC",
    "coherence",
    "fleet",
    "read",
    "spectral_matrix",
]
