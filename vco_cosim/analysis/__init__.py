"""Analysis of results: FRF estimates and exact sampled-data FRFs, peaks, index L (3.57).

- :mod:`vco_cosim.analysis.frf` - H1 / sweep estimates, discrete FRFs, the sampled-data
  closed loop, FMU linearisation.
- :mod:`vco_cosim.analysis.peaks` - resonance peaks and the peak-reduction table.
- :mod:`vco_cosim.analysis.index` - performance index L (3.57), RMS helpers.
"""

from vco_cosim.analysis.frf import (
    close_loop_sampled,
    discrete_frf,
    estimate_from_result,
    frf_db,
    h1_estimate,
    linearize_fmu,
    sweep_estimate,
)
from vco_cosim.analysis.index import performance_index, rms, window_mean
from vco_cosim.analysis.peaks import Peak, find_peaks_db, peak_table

__all__ = [
    "Peak",
    "close_loop_sampled",
    "discrete_frf",
    "estimate_from_result",
    "find_peaks_db",
    "frf_db",
    "h1_estimate",
    "linearize_fmu",
    "peak_table",
    "performance_index",
    "rms",
    "sweep_estimate",
    "window_mean",
]
