"""The world: what rays leaving the scene see, read from the world's node graph as a material's is
(shader_graph.py): Background and Emission shaders give Color x Strength, folded through value nodes. An
equirectangular Environment Texture, through Mix, Multiply and Strength, becomes the scene's environment image
(kernels.scene.Environment: its texels times their factor, turned by Mapping nodes' rotation), sampled by
luminance; the constant part stays the uniform ``world_radiance``. Anything else that varies stands in by its
mean, with a warning. Without nodes, ``world.color``; without an output node, black, as in Cycles."""

from __future__ import annotations

import numpy as np

from ...kernels.scene import IMAGE_INTERPOLATION, Environment
from .. import compat
from ..errors import ErrorLog
from .shader_graph import Notes, ShaderGraph
from .textures import linear_pixels
from .varying import Varying


def export_world(world, log: ErrorLog) -> tuple[np.ndarray, Environment]:
    """(3,) float32 uniform radiance that rays leaving the scene see, and the environment image on top."""
    if world is None:
        return np.zeros(3, np.float32), Environment()
    if not compat.uses_nodes(world):
        return np.array(world.color[:3], np.float32), Environment()
    output = compat.output_node(world.node_tree)
    if output is None:
        log.warn(f"world '{world.name}': no World Output node: black, as in Cycles")
        return np.zeros(3, np.float32), Environment()
    notes = Notes()
    graph = ShaderGraph(notes, fallback=world.color, world=True)
    closure = graph.closure(output.inputs["Surface"])
    if np.any(closure.albedo.mean() > 0):
        notes.add("problems", "a surface shader in the world lights nothing (Cycles reads its Background and "
                              "Emission)")
    if output.inputs.get("Volume") is not None and output.inputs["Volume"].is_linked:
        notes.add("problems", "its volume shader is not rendered")
    uniform, environment = split_environment(closure.emission, graph, notes, log)
    if notes.summary():
        log.warn(f"world '{world.name}': {notes.summary()}")
    if environment.present:
        environment.visible_camera = compat.world_visible_to_camera(world)
    return np.maximum(uniform, 0.0).astype(np.float32), environment


def split_environment(emission: Varying, graph: ShaderGraph, notes: Notes, log: ErrorLog):
    """The world's emission as (uniform radiance, Environment): terms that are one environment lookup times
    a colour make the image; the constant term is uniform; any other term stands in by its mean (noted)."""
    uniform = np.zeros(3)
    scale, lookup = np.zeros(3), None
    for factors, w in emission.terms.items():
        if not factors:
            uniform = uniform + w
        elif len(factors) == 1 and factors[0].source == "ENVIRONMENT" and (lookup is None or factors[0] == lookup):
            lookup = factors[0]
            scale = scale + w
        else:
            notes.add("unfolded", "a product of textures or a second environment image (its mean)")
            uniform = uniform + Varying({factors: w}).mean()
    if lookup is None:
        return uniform, Environment()
    image = graph.textures[lookup.name]
    pixels = linear_pixels(image, log)
    if pixels is None:
        return uniform + scale * np.asarray(lookup.mean), Environment()
    pixels = pixels.copy()
    pixels[..., :3] *= scale.astype(np.float32)
    return uniform, Environment(pixels=pixels, interpolation=IMAGE_INTERPOLATION[lookup.interpolation],
                                to_image=np.asarray(lookup.mapping, np.float64), name=image.name)
