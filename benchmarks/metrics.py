"""The error measure every benchmark reports (no Blender, no Mitsuba needed to import it)."""

from __future__ import annotations

import numpy as np


def rel_mse(image: np.ndarray, ref: np.ndarray) -> float:
    """Relative mean squared error, (image - ref)² / (ref² + 0.01) averaged over pixels and channels (the
    0.01 keeps near-black pixels from dominating)."""
    return float(np.mean((image - ref) ** 2 / (ref**2 + 0.01)))
