"""The world: a uniform background radiance, Background Color x Strength (else ``world.color``)."""

from __future__ import annotations

import numpy as np

from .. import compat
from ..errors import ErrorLog
from .materials import linked_node, socket_value


def export_world(world, log: ErrorLog) -> np.ndarray:
    """(3,) float32 radiance that rays leaving the scene see."""
    if world is None:
        return np.zeros(3, np.float32)
    if not compat.uses_nodes(world):
        return np.array(world.color[:3], np.float32)
    output = compat.output_node(world.node_tree)
    node = linked_node(output.inputs.get("Surface")) if output is not None else None
    if node is None:
        return np.zeros(3, np.float32)
    if node.type != "BACKGROUND":
        log.warn(f"world '{world.name}': shader '{node.name}' ({node.type}) is not supported; the world is black")
        return np.zeros(3, np.float32)
    ignored: list[str] = []
    colour = np.array(socket_value(node, "Color", ignored)[:3], np.float64)
    strength = float(socket_value(node, "Strength", ignored))
    if ignored:
        log.warn(f"world '{world.name}': ignored {', '.join(ignored)}; used the socket values (a uniform colour)")
    return (colour * strength).astype(np.float32)
