"""The scenes warptrace is measured on, and the scripts that build them."""

from __future__ import annotations

import glob
import os

FOLDER = os.path.dirname(os.path.abspath(__file__))


def scenes_to_render() -> list[str]:
    """Every .blend that is a scene to render: the bench scenes (built by ``make bench``), the fidelity scenes
    and the Cornell box (the fidelity folder's node library has no camera: the tools that export skip it)."""
    return (sorted(glob.glob(os.path.join(FOLDER, "bench", "*.blend")))
            + sorted(glob.glob(os.path.join(FOLDER, "fidelity", "*.blend")))
            + [os.path.join(FOLDER, "cornell_box.blend")])
