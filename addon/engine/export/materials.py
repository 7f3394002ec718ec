"""Materials: each Blender material becomes a Lambertian albedo and an emitted radiance.

Read from the node tree as Cycles would shade it, for the shaders warptrace models: Principled BSDF (Base
Color; Emission Color x Emission Strength), Diffuse BSDF (Color), Emission (Color x Strength), and Mix Shader
(its factor) and Add Shader over those: closures are weighted linearly, so albedo and emission mix too. Without nodes,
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


def shader_params(node, ignored: list[str], unsupported: list[str]) -> MaterialParams:
    """Albedo and emission of the shader ``node`` (None: an unconnected shader socket, which is black).
    Mix and Add shaders combine their inputs linearly, as Cycles weights closures; a node warptrace does not
    model is named in ``unsupported`` and contributes nothing."""
    black = MaterialParams((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    if node is None:
        return black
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
    if node.type in {"MIX_SHADER", "ADD_SHADER"}:
        shaders = [sock for sock in node.inputs if sock.type == "SHADER"]
        a, b = (shader_params(linked_node(sock), ignored, unsupported) for sock in shaders[:2])
        if node.type == "ADD_SHADER":
            wa = wb = 1.0
        else:
            fac = min(max(float(socket_value(node, node.inputs[0].name, ignored)), 0.0), 1.0)
            wa, wb = 1.0 - fac, fac
        return MaterialParams(tuple(wa * x + wb * y for x, y in zip(a.albedo, b.albedo)),
                              tuple(wa * x + wb * y for x, y in zip(a.emission, b.emission)))
    unsupported.append(f"'{node.name}' ({node.type})")
    return black


def principled_nodes(node) -> list:
    """The Principled BSDFs that feed ``node`` through Mix and Add shaders (for the layer warnings)."""
    if node is None:
        return []
    if node.type == "BSDF_PRINCIPLED":
        return [node]
    if node.type in {"MIX_SHADER", "ADD_SHADER"}:
        return [p for sock in node.inputs if sock.type == "SHADER" for p in principled_nodes(linked_node(sock))]
    return []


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
    unsupported: list[str] = []
    params = shader_params(surface, ignored, unsupported)
    if unsupported and surface.type not in {"MIX_SHADER", "ADD_SHADER"}:
        log.warn(f"material '{material.name}': shader {unsupported[0]} is not supported, "
                 "rendered as diffuse with its viewport colour")
        return fallback
    if unsupported:
        log.warn(f"material '{material.name}': shaders {', '.join(unsupported)} are not supported and "
                 "contribute nothing to the mix")
    if ignored:
        log.warn(f"material '{material.name}': ignored {', '.join(ignored)}; used the socket values")
    layers = [layer for node in principled_nodes(surface) for layer in compat.principled_unmodelled_layers(node)]
    if layers:
        log.warn(f"material '{material.name}': Principled BSDF {', '.join(layers)} not modelled; "
                 "rendered as Lambertian with its Base Color (Cycles will differ)")
    return params
