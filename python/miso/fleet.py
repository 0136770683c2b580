"""Many recordings, one estimate: each file is streamed into its own Welch accumulator (its
own segments; none spans two files) and the accumulators are merged in path order.

With a ``dask.distributed.Client``, each file is read on a worker and only its Welch state
(a few hundred kB, not the samples) travels back; the merge is done here, in path order, so
the result is the same to the bit with or without a client and for any number of workers.
"""

import os

from . import _miso, _options
from ._core import Accumulator, _path_key
from ._miso import ChannelError, OptionError
from ._result import CoherenceResult


def _worker_threads():
    """On a Dask worker, its thread count (each of its threads runs one file); else None."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return None
    threads = getattr(getattr(worker, "state", None), "nthreads", None)
    return threads or getattr(worker, "nthreads", None)


def _file_state(path, mode, selection, read, welch):
    """One file's Welch state: ``(info, state bytes)``. Runs where the file is read: on a
    Dask worker with as many threads as it runs tasks at once (the bits do not depend on
    it), so that workers do not compete for the cores."""
    threads = _worker_threads()
    if mode == "coherence":
        inputs, output = selection
        return _miso.stream_coherence(path, read, welch, inputs, output, None, threads)
    return _miso.stream_columns(path, read, welch, selection, threads)


def _states(paths, mode, selection, read, welch, client):
    paths = [os.fsdecode(p) for p in paths]
    if not paths:
        raise OptionError("fleet: no files given")
    if client is None:
        return paths, [_file_state(p, mode, selection, read, welch) for p in paths]
    futures = client.map(
        _file_state, paths, mode=mode, selection=selection, read=read, welch=welch, pure=False
    )
    return paths, client.gather(futures)


def _merged(paths, results):
    first_info, first_state = results[0]
    names = list(first_info["names"])
    total = Accumulator.from_bytes(first_state, names)
    for path, (info, state) in zip(paths[1:], results[1:]):
        if list(info["names"]) != names:
            raise ChannelError(
                f"fleet: {path} gives the channels {', '.join(info['names'])}, "
                f"{paths[0]} gives {', '.join(names)}"
            )
        total.merge(Accumulator.from_bytes(state, names))
    warnings = [w for info, _ in results for w in info["warnings"]]
    return total, warnings


def _welch(nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window):
    return _options.welch_args(
        nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window
    )


def accumulate(
    paths,
    client=None,
    columns=None,
    fs=None,
    nperseg=4096,
    overlap=0.5,
    noverlap=None,
    nfft=None,
    window="hann",
    detrend="constant",
    scaling="density",
    symmetric_window=False,
    **read_options,
):
    """The merged :class:`~miso.Accumulator` of ``paths`` (in path order).

    ``columns`` (names, 0-based ints or 1-based number strings; default every column but the
    time column) are the channels, in that order, as ``spectral spectra --columns`` takes
    them. ``client`` is an optional ``dask.distributed.Client``. The Welch and reading
    options are those of :func:`miso.coherence`.
    """
    welch = _welch(nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window)
    read = _options.read_args(fs, read_options, "accumulate")
    if columns is not None:
        if isinstance(columns, (str, int)):
            columns = [columns]
        columns = [_path_key(c) for c in columns]
    paths, results = _states(paths, "columns", columns, read, welch, client)
    total, _ = _merged(paths, results)
    return total


def coherence(
    paths,
    inputs=None,
    output=None,
    client=None,
    fs=None,
    nperseg=4096,
    overlap=0.5,
    noverlap=None,
    nfft=None,
    window="hann",
    detrend="constant",
    level=0.95,
    band=None,
    scaling="density",
    symmetric_window=False,
    **read_options,
):
    """MISO coherence of the merged estimate of ``paths``: as :func:`miso.coherence` on each
    file (same column choice and options), the Welch sums merged in path order, then
    conditioned. ``client`` is an optional ``dask.distributed.Client``."""
    welch = _welch(nperseg, overlap, noverlap, nfft, window, detrend, scaling, symmetric_window)
    read = _options.read_args(fs, read_options, "coherence")
    level = float(level)
    _options.parse_band(band, float("inf"))
    if inputs is not None:
        if isinstance(inputs, (str, int)):
            inputs = [inputs]
        inputs = [_path_key(k) for k in inputs]
    if output is not None:
        output = _path_key(output)
    paths, results = _states(paths, "coherence", (inputs, output), read, welch, client)
    total, warnings = _merged(paths, results)
    names = total.names
    q = len(names) - 1
    analysis = total._raw.analyse(list(range(q)), q, names[:q], level)
    source = paths[0] if len(paths) == 1 else f"{paths[0]} and {len(paths) - 1} more files"
    return CoherenceResult(analysis, names[:q], names[q], source, band, warnings)
