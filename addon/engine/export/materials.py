"""Materials: each Blender material becomes a Lambertian albedo and an emitted radiance.

Read from the node tree as Cycles would shade it, for the shaders warptrace models: Principled BSDF (Base
Color; Emission Color x Emission Strength), Diffuse BSDF (Color), Emission (Color x Strength). Without nodes,
``diffuse_color``; without a material, Blender's default grey. Anything else falls back to a socket's default
value or to ``diffuse_color``, with one warning per material naming what was ignored; so do the Principled
BSDF's layers that are switched on but not modelled (its default specular 0.5, for one).
"""

from __future__ import annotations

from dataclasses import dataclass

from ...kernels.scene import DEFAULT_ALBEDO
from .. import compat
from ..errors import ErrorLog


@dataclass(frozen=True)
class MaterialParams:
    albedo: tuple[float, float, float]
    emission: tuple[float, float, float]


DEFAULT_MATERIAL = MaterialParams(DEFAULT_ALBEDO, (0.0, 0.0, 0.0))


def _rgb(value) -> tuple[float, float, float]:
    return (float(value[0]), float(value[1]), float(value[2]))


def _scaled(rgb, s: float) -> tuple[float, float, float]:
    return (rgb[0] * s, rgb[1] * s, rgb[2] * s)


def linked_node(socket):
    """The node feeding ``socket``, through reroutes; None when nothing is linked."""
    while socket is not None and socket.is_linked:
        node = socket.links[0].from_node
        if node.type != "REROUTE":
            return node
        socket = node.inputs[0]
    return None


def socket_value(node, name: str, ignored: list[str]):
    """A socket's own value; if a texture or other node drives it, that is not modelled: say so."""
    socket = node.inputs.get(name)
    if socket is None:
        return None
    if socket.is_linked:
        src = linked_node(socket)
        ignored.append(f"'{src.name if src else 'link'}' into {node.name}.{name}")
    return socket.default_value


def shader_params(node, ignored: list[str]) -> MaterialParams | None:
    """Albedo and emission of one shader node, or None for a node warptrace does not model."""
    if node.type == "BSDF_PRINCIPLED":
        albedo = _rgb(socket_value(node, "Base Color", ignored))
        colour_socket = compat.principled_emission_color(node)
        colour = _rgb(socket_value(node, colour_socket.name, ignored)) if colour_socket else (0.0, 0.0, 0.0)
        strength = socket_value(node, "Emission Strength", ignored)
        return MaterialParams(albedo, _scaled(colour, float(strength if strength is not None else 1.0)))
    if node.type == "BSDF_DIFFUSE":
        return MaterialParams(_rgb(socket_value(node, "Color", ignored)), (0.0, 0.0, 0.0))
    if node.type == "EMISSION":
        colour = _rgb(socket_value(node, "Color", ignored))
        return MaterialParams((0.0, 0.0, 0.0), _scaled(colour, float(socket_value(node, "Strength", ignored))))
    return None


def export_material(material, log: ErrorLog) -> MaterialParams:
    """What warptrace renders for ``material`` (None: no material, Blender's default grey)."""
    if material is None:
        return DEFAULT_MATERIAL
    fallback = MaterialParams(_rgb(material.diffuse_color), (0.0, 0.0, 0.0))
    if not compat.uses_nodes(material):
        return fallback
    output = compat.output_node(material.node_tree)
    if output is None:
        return fallback
    surface = linked_node(output.inputs.get("Surface"))
    if surface is None:
        # Cycles renders an unconnected surface black.
        return MaterialParams((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    ignored: list[str] = []
    params = shader_params(surface, ignored)
    if params is None:
        log.warn(f"material '{material.name}': shader '{surface.name}' ({surface.type}) is not supported, "
                 "rendered as diffuse with its viewport colour")
        return fallback
    if ignored:
        log.warn(f"material '{material.name}': ignored {', '.join(ignored)}; used the socket values")
    if surface.type == "BSDF_PRINCIPLED":
        layers = compat.principled_unmodelled_layers(surface)
        if layers:
            log.warn(f"material '{material.name}': Principled BSDF {', '.join(layers)} not modelled; "
                     "rendered as Lambertian with its Base Color (Cycles will differ)")
    return params
