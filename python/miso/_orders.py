"""Run-ups: the engine speed from a tacho, as ``spectral rpm-map --tacho`` computes it."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from numpy.typing import NDArray

from . import _miso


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
