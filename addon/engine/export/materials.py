"""Materials: each Blender material becomes a Lambertian albedo and an emitted radiance, its node graph read as
Cycles reads it (shader_graph.py: links through groups, reroutes and muted nodes; value nodes folded to
constants; every other BSDF a diffuse surface of its own colour; image textures and colour attributes read per
hit where the graph stays linear in them (varying.py), other non-constant inputs a documented constant).
Without nodes, ``diffuse_color``; without a material, Blender's default grey; without an output node, black,
as in Cycles. One warning per material names everything stood in or left out.

A surface that is wholly Transparent BSDF is not drawn (Cycles shows what lies behind it); a partly
transparent one is drawn opaque, and a Holdout black, each said in the warning.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...kernels.scene import DEFAULT_ALBEDO
from .. import compat
from ..errors import ErrorLog
from .shader_graph import Closure, Notes, ShaderGraph
from .varying import Varying

OPAQUE_BELOW = 1e-3
"""A surface whose Transparent BSDF weight is within this of 1 (and that reflects and emits nothing else) is
wholly transparent: not drawn."""


@dataclass(frozen=True)
class MaterialParams:
    albedo: tuple[float, float, float]
    """The albedo, or where it varies over the surface its mean (varying.py)."""
    emission: tuple[float, float, float]
    visible: bool = True
    """False: the surface is not drawn (wholly transparent)."""
    albedo_varying: Varying | None = None
    """The albedo read per hit from textures or colour attributes; None: the constant ``albedo``."""
    emission_varying: Varying | None = None
    images: tuple = ()
    """The Blender images its lookups read."""

    @property
    def lookups(self) -> set:
        return set().union(*(v.lookups for v in (self.albedo_varying, self.emission_varying) if v is not None))


DEFAULT_MATERIAL = MaterialParams(DEFAULT_ALBEDO, (0.0, 0.0, 0.0))
BLACK = MaterialParams((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _rgb(value) -> tuple[float, float, float]:
    return (float(value[0]), float(value[1]), float(value[2]))


def export_material(material, log: ErrorLog) -> MaterialParams:
    """What warptrace renders for ``material`` (None: no material, Blender's default grey)."""
    if material is None:
        return DEFAULT_MATERIAL
    viewport = _rgb(material.diffuse_color)
    if not compat.uses_nodes(material):
        return MaterialParams(viewport, (0.0, 0.0, 0.0))
    output = compat.output_node(material.node_tree)
    if output is None:
        log.warn(f"material '{material.name}': no Material Output node (a material made for another renderer?): "
                 "black, as in Cycles")
        return BLACK
    notes = Notes()
    graph = ShaderGraph(notes, fallback=viewport, per_hit=True)
    closure = graph.closure(output.inputs["Surface"])
    for socket, what in (("Volume", "its volume shader is not rendered"),
                         ("Displacement", "its displacement is not rendered")):
        if output.inputs.get(socket) is not None and output.inputs[socket].is_linked:
            notes.add("problems", what)
    params = surface_params(closure, notes)
    if params.lookups:
        params = replace(params, images=tuple(graph.textures.values()))
    if notes.summary():
        log.warn(f"material '{material.name}': {notes.summary()}")
    return params


def surface_params(closure: Closure, notes: Notes) -> MaterialParams:
    """The surface warptrace draws for ``closure``: its albedo and emission; not drawn where it is wholly
    transparent; transparency in part and holdouts said in ``notes``."""
    transparent = float(np.mean(closure.transparent))
    rest = float(np.max(closure.albedo.mean(), initial=0.0) + np.max(closure.emission.mean(), initial=0.0))
    if transparent >= 1.0 - OPAQUE_BELOW and rest <= OPAQUE_BELOW:
        tint = "" if np.allclose(closure.transparent, 1.0, atol=OPAQUE_BELOW) else " (its tint is not modelled)"
        notes.add("problems", f"wholly transparent: not drawn, as Cycles shows what lies behind it{tint}")
        return MaterialParams((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), visible=False)
    if transparent > 0.0:
        notes.add("problems", f"transparency {transparent:.2f} is not modelled: drawn opaque")
    if closure.holdout > 0.0:
        notes.add("problems", "its holdout is drawn black (the film's alpha is not cut out)")
    albedo, emission = closure.albedo, closure.emission
    return MaterialParams(_rgb(albedo.mean()), _rgb(emission.mean()),
                          albedo_varying=None if albedo.is_constant else albedo,
                          emission_varying=None if emission.is_constant else emission)
