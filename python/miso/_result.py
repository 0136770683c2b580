"""`CoherenceResult`: what a MISO analysis gives, as numpy arrays and dicts keyed by input."""

from __future__ import annotations

from typing import Any, List, Tuple

import numpy as np
from numpy.typing import NDArray

from . import _options


def _keyed(names, arrays):
    return dict(zip(names, arrays))


class CoherenceResult:
    """Ordered conditioning of an output on inputs, with its statistics.

    Per-bin quantities are float64 numpy arrays over ``frequency_hz``; per-input ones are
    dicts keyed by input name, in conditioning order.

    Attributes
    ----------
    inputs, output : list of str, str
        Input names in conditioning order, and the output's name.
    frequency_hz, output_psd, multiple, noise_psd : ndarray
        Bin frequencies, the output autospectrum, the multiple coherence and the noise
        spectrum (output not explained by the inputs).
    ordinary, partial, partial_all_others : dict of ndarray
        Ordinary coherence of each input with the output, ordered partial coherence (input
        ``i`` conditioned on the inputs before it), and partial coherence on all other inputs.
    conditioned_input_psd, coherent_output_psd : dict of ndarray
        Autospectrum of each conditioned input and the output spectrum it explains.
    frf : dict of complex ndarray
        Conditioned frequency response of each input.
    segments : int
        Averaged Welch segments ``n_s``.
    averages : float
        Welch's equivalent independent averages ``n_d`` (window overlap counted).
    averages_per_bin : ndarray
        ``n_d`` per bin (half of it at DC and at Nyquist).
    fs, samples, settings : float, int, dict
        Sampling rate, samples per channel, and the Welch settings.
    level, alpha : float
        Confidence level of the intervals and ``1 - level``, the significance of the
        significance levels.
    ordinary_lo, ordinary_hi, partial_lo, partial_hi, partial_all_others_lo, partial_all_others_hi : dict of ndarray
        Confidence limits at ``level``.
    multiple_lo, multiple_hi : ndarray
        Confidence limits of the multiple coherence.
    significance : dict of ndarray
        Per input, the level below which its partial coherence is indistinguishable from 0.
    ordinary_significance, all_others_significance, multiple_significance : ndarray
        The same for ordinary coherence, partial coherence on all others, and multiple
        coherence.
    ordinary_random_error, partial_random_error, frf_magnitude_random_error,
    frf_phase_sd_rad, coherent_output_psd_random_error : dict of ndarray
        Normalised random errors (phase: standard deviation in radians).
    multiple_random_error, output_psd_random_error, noise_psd_random_error : ndarray
    ordinary_bias_corrected, partial_bias_corrected : dict of ndarray
    multiple_bias_corrected : ndarray
    band : tuple of float
        The summary band ``(lo, hi)`` in Hz.
    source : str
        Where the data came from (a path, ``<DataFrame>``, ``<dict>``, ``<array>``).
    warnings : list of str
        What the reader flagged (a truncated block dropped, channels of unequal length,
        channels left out of the default choice).
    left_out : list of str
        With no ``inputs`` or ``output`` given, the channels left out of the default choice
        because their length or sampling rate differs from the largest set of channels
        that share one (a stray short MATLAB variable, a channel group at another rate);
        ``warnings`` says why. Empty when every channel was used or channels were named.
    miso_warnings : dict
        Counts of degenerate bins from the conditioning (see ``spectral::MisoWarnings``).
    """

    def __init__(self, analysis, inputs, output, source, band=None, warnings=(), left_out=()):
        self.inputs = list(inputs)
        self.output = output
        self.source = source
        self.warnings = list(warnings)
        self.left_out = list(left_out)
        self._columns = analysis["columns"]
        settings = analysis["settings"]
        self.settings = settings
        self.fs = settings["fs"]
        self.samples = analysis["samples"]
        self.segments = analysis["segments"]
        self.frequency_hz = analysis["frequency_hz"]
        self.output_psd = analysis["output_psd"]
        self.multiple = analysis["multiple"]
        self.noise_psd = analysis["noise_psd"]
        names = self.inputs
        for key in (
            "ordinary",
            "partial",
            "partial_all_others",
            "conditioned_input_psd",
            "conditioned_output_psd",
            "coherent_output_psd",
            "frf",
        ):
            setattr(self, key, _keyed(names, analysis[key]))
        self.miso_warnings = analysis["warnings"]
        self._summary = analysis["summary"]
        stats = analysis["statistics"]
        self.level = stats["level"]
        self.alpha = stats["alpha"]
        self.averages = stats["equivalent_averages"]
        self.averages_per_bin = stats["averages_per_bin"]
        for key in (
            "ordinary_lo",
            "ordinary_hi",
            "partial_lo",
            "partial_hi",
            "partial_all_others_lo",
            "partial_all_others_hi",
            "ordinary_random_error",
            "partial_random_error",
            "frf_magnitude_random_error",
            "frf_phase_sd_rad",
            "coherent_output_psd_random_error",
            "ordinary_bias_corrected",
            "partial_bias_corrected",
        ):
            setattr(self, key, _keyed(names, stats[key]))
        self.significance = _keyed(names, stats["partial_significance"])
        self.ordinary_significance = stats["ordinary_significance"]
        self.all_others_significance = stats["partial_all_others_significance"]
        for key in (
            "multiple_lo",
            "multiple_hi",
            "multiple_significance",
            "multiple_random_error",
            "output_psd_random_error",
            "noise_psd_random_error",
            "multiple_bias_corrected",
        ):
            setattr(self, key, stats[key])
        self.band = _options.parse_band(band, self.fs)

    def columns(self) -> List[Tuple[str, NDArray[Any]]]:
        """``[(name, array)]``: the per-bin table's columns, in the CLI CSV's order."""
        return list(self._columns)

    def to_pandas(self) -> Any:
        """The per-bin table as a DataFrame: exactly the columns (names, order and values)
        of the CSV that ``spectral coherence -o`` writes."""
        import pandas as pd

        return pd.DataFrame({name: values for name, values in self._columns}, copy=False)

    def summary(self, band: Any = None) -> Any:
        """Per input, over the band: min/mean/max of ordinary and partial coherence (NaN
        bins left out), the significance level of the partial coherence at an interior bin,
        and in how many bins the partial coherence exceeds it; a last row for the multiple
        coherence. As the summary ``spectral coherence`` prints. A DataFrame indexed by input.
        """
        import pandas as pd

        lo, hi = self.band if band is None else _options.parse_band(band, self.fs)
        rows = self._summary.rows(float(lo), float(hi))
        columns = [
            "input", "ordinary_min", "ordinary_mean", "ordinary_max", "partial_min",
            "partial_mean", "partial_max", "significance_level", "significant_bins", "bins",
        ]
        return pd.DataFrame(rows, columns=columns).set_index("input")

    def __repr__(self):
        return (
            f"<CoherenceResult {self.source}: output {self.output!r}, inputs {self.inputs}, "
            f"{len(self.frequency_hz)} bins, fs {self.fs} Hz, n_s {self.segments}, "
            f"n_d {self.averages:.1f}>"
        )
