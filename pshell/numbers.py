"""Small helpers for presenting numbers to users."""

import numpy as np


def round_down(x, digits=4):
    """``x`` to ``digits`` significant digits as text, never above ``x`` (a suggested timestep must
    not round up past the stability limit)."""
    if x <= 0 or not np.isfinite(x):
        return f"{x:.{digits}g}"
    text = f"{x:.{digits}g}"
    if float(text) <= x:
        return text
    unit = 10.0 ** (int(np.floor(np.log10(x))) - digits + 1)
    return f"{float(text) - unit:.{digits}g}"
