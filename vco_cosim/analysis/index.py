"""Performance index L (3.57) and RMS helpers (defined in :mod:`vco_cosim.metrics`)."""

from vco_cosim.metrics import (
    index_times,
    performance_index,
    rms,
    rms_reduction_db,
    window_mean,
)

__all__ = ["index_times", "performance_index", "rms", "rms_reduction_db", "window_mean"]
