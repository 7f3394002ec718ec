"""The bounding box of a point array, a column at a time: numpy reduces an (N, 3) array along axis 0 about
twenty times slower than three strided columns (docs/decisions.md, "Layout work on the CPU")."""

from __future__ import annotations

import numpy as np


def point_bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners of the box around ``points`` (N, D), N >= 1, in their dtype."""
    columns = range(points.shape[1])
    return (np.array([points[:, k].min() for k in columns], points.dtype),
            np.array([points[:, k].max() for k in columns], points.dtype))
