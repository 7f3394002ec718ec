"""Blender's shader node graphs read as Cycles reads them, within warptrace's model: a surface is a Lambertian
albedo plus an emitted radiance, so a graph is folded to those two constants at export.

- **Links** are followed through reroutes, node groups (nested, linked from libraries: a Group Input is the
  group node's input in the graph around it), and muted nodes (their internal links pass an input through;
  an output with none is as if unlinked). A muted or invalid link is no link. Sockets convert as in Cycles: a
  colour read as a value is its luminance (Rec. 709 weights), a vector's is the mean of its components, a value
  read as a colour or vector is that value three times.
- **Values** fold as Cycles' SVM nodes compute them (shader_math.py): RGB, Value, Blackbody, Math, Mix (float,
  vector, colour; every blend mode) and the legacy MixRGB, Invert, Hue/Saturation/Value, Gamma,
  Bright/Contrast, Separate/Combine Color (RGB, HSV, HSL) and XYZ, Map Range, Clamp, Color Ramp and RGB Curves
  (by Blender's own evaluation of the ramp and curves).
- **Closures**: Diffuse BSDF (its Color), Principled BSDF (Base Color; Emission Color x Strength; Alpha below 1
  is that much Transparent BSDF), Emission and Background (Color x Strength), Mix Shader ((1 - Fac) A + Fac B)
  and Add Shader (A + B) combine linearly, as Cycles weights closures.
- **Stand-ins**, each named in the material's one warning: every other BSDF (Glossy, Glass, Refraction,
  Translucent, Velvet and Sheen, Toon, Hair, Metallic, Subsurface, Specular) is a Lambertian surface of its own
  Color, inside a mix or not, so a red glossy car paint is a red diffuse surface; so are the Principled BSDF's
  metallic, transmission, coat, sheen, subsurface and specular layers (its Base Color). What cannot fold to a
  constant is the constant that stands for it: an Image or Environment Texture its image's mean colour
  (decoded to linear; over the sphere's solid angle for an environment), a Checker Texture the mean of its
  two colours, a Fresnel or Layer Weight factor its mean over a cosine-weighted hemisphere; anything else
  (other textures, geometry and attribute inputs) the value its input socket holds unlinked.
- **Transparent BSDF** and **Holdout** are kept apart (``Closure.transparent``, ``Closure.holdout``): the
  material decides what is drawn (materials.py).

Nothing here reads a texture per hit: issue 20's kernels will.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from .. import compat
from . import shader_math
from .colour import REC709_LUMINANCE
from .images import image_mean_rgba
from .varying import Lookup, Varying, as_value, as_varying, clamped

MAX_DEPTH = 100
"""Steps in one path from an output node (each link followed, each node whose inputs are being read) before
the path is cut: the socket where it is cut takes its own value, and the warning says where. Blender marks a
cyclic link invalid, and invalid links are no links, so only an absurdly long chain gets here; the bound keeps
the evaluation well inside Python's recursion limit (about seven frames a node), which bpy 5.0 reports as a
MemoryError rather than a RecursionError."""


STAND_IN_BSDFS = {
    "BSDF_GLOSSY": "Glossy BSDF", "BSDF_ANISOTROPIC": "Anisotropic BSDF", "BSDF_GLASS": "Glass BSDF",
    "BSDF_REFRACTION": "Refraction BSDF", "BSDF_TRANSLUCENT": "Translucent BSDF", "BSDF_VELVET": "Velvet BSDF",
    "BSDF_SHEEN": "Sheen BSDF", "BSDF_TOON": "Toon BSDF", "BSDF_HAIR": "Hair BSDF",
    "BSDF_HAIR_PRINCIPLED": "Principled Hair BSDF", "BSDF_METALLIC": "Metallic BSDF",
    "SUBSURFACE_SCATTERING": "Subsurface Scattering", "EEVEE_SPECULAR": "Specular BSDF",
    "BSDF_RAY_PORTAL": "Ray Portal BSDF",
}
"""Shaders drawn as a Lambertian surface of their own colour (the module's docstring)."""


@dataclass
class Closure:
    """What a shader contributes: a Lambertian albedo and an emitted radiance (each a Varying: constant, or
    read per hit from textures), a Transparent BSDF's colour ((3,) float64) and a Holdout's weight."""

    albedo: Varying = field(default_factory=lambda: Varying.constant(0.0))
    emission: Varying = field(default_factory=lambda: Varying.constant(0.0))
    transparent: np.ndarray = field(default_factory=lambda: np.zeros(3))
    holdout: float = 0.0

    def __post_init__(self):
        self.albedo = as_varying(self.albedo)
        self.emission = as_varying(self.emission)

    def scaled(self, w) -> "Closure":
        """Weighed by ``w``: a number, or a Varying factor (whose mean weighs the transparency and holdout)."""
        mean = float(w.mean()[0]) if isinstance(w, Varying) else w
        return Closure(self.albedo * w, self.emission * w, self.transparent * mean, self.holdout * mean)

    def __add__(self, other: "Closure") -> "Closure":
        return Closure(self.albedo + other.albedo, self.emission + other.emission,
                       self.transparent + other.transparent, self.holdout + other.holdout)


@dataclass
class Notes:
    """What the evaluation of one material (or light, or world) stood in or could not read, for its one
    warning: each kind a list of short phrases, kept in order and without repeats."""

    stand_ins: list = field(default_factory=list)
    unfolded: list = field(default_factory=list)
    problems: list = field(default_factory=list)

    def add(self, kind: str, text: str) -> None:
        items = getattr(self, kind)
        if text not in items:
            items.append(text)

    def summary(self) -> str:
        parts = []
        if self.stand_ins:
            parts.append("drawn as diffuse of their colour: " + ", ".join(self.stand_ins))
        if self.unfolded:
            parts.append("not constant, stood in by a constant: " + ", ".join(self.unfolded))
        if self.problems:
            parts.append(", ".join(self.problems))
        return "; ".join(parts)


def _label(node) -> str:
    return f"'{node.name}'" if node.name == node.bl_label or not node.bl_label else f"'{node.name}' ({node.bl_label})"


class ShaderGraph:
    """Evaluates the sockets and closures of one node tree (and the groups inside it) for one material, light
    or world; ``fallback`` is the colour of a shader with none of its own (the material's viewport colour)."""

    def __init__(self, notes: Notes, fallback=(0.8, 0.8, 0.8), per_hit: bool = False, world: bool = False):
        self.notes = notes
        self.fallback = np.asarray(fallback, np.float64)[:3]
        self.per_hit = per_hit or world
        """Whether image textures and colour attributes are read per hit (materials), or stood in by
        constants (a light's node tree)."""
        self.world = world
        """The world's tree: Environment Textures are read per direction (world.py), nothing else is."""
        self.images: dict = {}
        self.textures: dict = {}
        """name_full -> the images that per-hit lookups read."""
        self.depth = 0

    # -- following links -------------------------------------------------------------------------------------

    def source(self, socket, groups: tuple):
        """The output socket that feeds input ``socket`` and the group context it lives in, through reroutes,
        groups and muted nodes, or None where nothing does (the socket's own value counts)."""
        link = next((lk for lk in getattr(socket, "links", ()) if lk.is_valid and not getattr(lk, "is_muted", False)),
                    None)
        if link is None:
            return None
        with self.step(socket) as cut:
            return None if cut else self.resolve_output(link.from_socket, groups)

    @contextmanager
    def step(self, socket):
        """One step deeper along the current path (a link, or a node being read); gives whether the path went
        past MAX_DEPTH there (then the caller stops)."""
        self.depth += 1
        cut = self.depth > MAX_DEPTH
        if cut:
            self.notes.add("problems", f"a path of more than {MAX_DEPTH} links and nodes (a chain too long, or "
                                       f"groups nested too deep) cut at '{socket.node.name}'.{socket.name}")
        try:
            yield cut
        finally:
            self.depth -= 1

    def resolve_output(self, out, groups: tuple):
        node = out.node
        if node.type == "REROUTE":
            return self.source(node.inputs[0], groups)
        if node.mute:
            through = next((lk.from_socket for lk in node.internal_links if lk.to_socket == out), None)
            return None if through is None else self.source(through, groups)
        if node.type == "GROUP":
            tree = node.node_tree
            if tree is None:
                self.notes.add("problems", f"group {_label(node)} has no node tree")
                return None
            if getattr(getattr(tree, "original", tree), "is_missing", False):  # the evaluated copy says False
                library = tree.library.filepath if tree.library is not None else "?"
                self.notes.add("problems", f"group {_label(node)} is missing (its library {library} did not load)")
                return None
            group_out = next((n for n in tree.nodes if n.type == "GROUP_OUTPUT" and n.is_active_output), None) \
                or next((n for n in tree.nodes if n.type == "GROUP_OUTPUT"), None)
            if group_out is None:
                return None
            inner = next((s for s in group_out.inputs if s.identifier == out.identifier), None)
            return None if inner is None else self.source(inner, groups + (node,)) \
                or ("default", inner, groups + (node,))
        if node.type == "GROUP_INPUT":
            if not groups:
                return None
            outer_node = groups[-1]
            outer = next((s for s in outer_node.inputs if s.identifier == out.identifier), None)
            if outer is None:
                return None
            return self.source(outer, groups[:-1]) or ("default", outer, groups[:-1])
        return ("output", out, groups)

    # -- values ----------------------------------------------------------------------------------------------

    def value(self, socket, groups: tuple = (), want: str | None = None):
        """The constant an input socket holds: a float for a value socket, (3,) float64 for a colour or vector
        one (or as ``want``: 'VALUE', 'RGBA', 'VECTOR')."""
        want = want or socket.type
        src = self.source(socket, groups)
        if src is None:
            return convert(default_of(socket), socket.type, want)
        kind, out, ctx = src
        if kind == "default":  # a group's socket that nothing feeds: its own value
            return convert(default_of(out), out.type, want)
        value = self.output_value(out, ctx)
        if value is None:  # not folded and no stand-in: the socket's own value, as if unlinked
            return convert(default_of(socket), socket.type, want)
        return convert(value, out.type, want)

    def output_value(self, out, groups: tuple):
        """The constant an output socket gives (folded, or a stand-in with a note)."""
        node = out.node
        inputs = NodeInputs(self, node, groups)
        with self.step(out) as cut:
            if cut:
                return None
            folded = shader_math.fold(node, out, inputs)
            if folded is not None:
                return folded
            stand_in = self.stand_in_value(node, out, inputs)
        if stand_in is not None:
            return stand_in
        self.notes.add("unfolded", f"{_label(node)} (its socket's own value)")
        return None  # the caller's socket keeps its own value

    def stand_in_value(self, node, out, inputs):
        """A documented constant for what cannot fold (the module's docstring), with a note."""
        if node.type in {"TEX_IMAGE", "TEX_ENVIRONMENT"} and out.identifier in {"Color", "Alpha"}:
            mean = self.image_mean(node.image, environment=node.type == "TEX_ENVIRONMENT")
            if mean is None:
                self.notes.add("unfolded", f"{_label(node)} (no image: magenta)")
                mean = np.array([1.0, 0.0, 1.0, 1.0])
            else:
                self.notes.add("unfolded", f"{_label(node)} (its image's mean colour)")
            return mean[:3] if out.identifier == "Color" else float(mean[3])
        if node.type == "TEX_CHECKER":
            self.notes.add("unfolded", f"{_label(node)} (the mean of its two colours)")
            mean = 0.5 * (inputs.colour("Color1") + inputs.colour("Color2"))
            return mean if out.identifier == "Color" else 0.5
        if node.type == "FRESNEL":
            self.notes.add("unfolded", f"{_label(node)} (its mean over the hemisphere)")
            return shader_math.mean_fresnel(inputs.value("IOR"))
        if node.type == "LAYER_WEIGHT":
            self.notes.add("unfolded", f"{_label(node)} (its mean over the hemisphere)")
            return shader_math.mean_layer_weight(inputs.value("Blend"), out.identifier)
        return None

    def image_mean(self, image, environment: bool = False):
        """(4,) the image's mean RGBA in scene-linear (sRGB decoded), over its pixels, or for an equirectangular
        environment weighted by each row's solid angle; None without pixels (a missing file)."""
        if image is None:
            return None
        key = (image.name_full, environment)
        if key not in self.images:
            self.images[key] = image_mean_rgba(image, environment)
        return self.images[key]

    # -- values read per hit ---------------------------------------------------------------------------------

    def varying(self, socket, groups: tuple = (), want: str | None = None) -> Varying:
        """What an input socket holds as a Varying: read per hit where it comes from an image texture or a
        colour attribute through nodes that stay linear in them (varying.py), else the constant ``value``
        gives. Only with ``per_hit``."""
        want = want or socket.type
        src = self.source(socket, groups) if self.per_hit else None
        if src is not None and src[0] == "output":
            _, out, ctx = src
            with self.step(out) as cut:
                v = None if cut else self.output_varying(out, ctx)
            if v is not None and not v.is_constant:
                v = self.converted(v, out, want)
                if v is not None:
                    return v
        return Varying.constant(self.value(socket, groups, want))

    def converted(self, v: Varying, out, want: str) -> Varying | None:
        """``v`` (from output ``out``) as socket type ``want``: a colour read as a value is its luminance; too
        many terms, or a luminance of a product, fold to the mean (None, with a note)."""
        if want == "VALUE" and out.type == "RGBA":
            v = as_value(v, REC709_LUMINANCE)
        if v is None or v.too_long():
            self.notes.add("unfolded", f"{_label(out.node)} (read per hit only through Mix, Multiply, Add and "
                                       "shader mixes: its mean here)")
            return None
        return v

    def clamped_factor(self, socket, groups: tuple):
        """A mix factor clamped to [0, 1]: a number, or a Varying lookup flagged to clamp."""
        fac = self.varying(socket, groups, "VALUE")
        if fac.is_constant:
            return min(max(float(fac.mean()[0]), 0.0), 1.0)
        c = clamped(fac)
        if c is None:
            self.notes.add("unfolded", f"{_label(socket.node)}'s factor (a sum of textures, clamped: its mean)")
            return min(max(float(fac.mean()[0]), 0.0), 1.0)
        return c

    def output_varying(self, out, groups: tuple) -> Varying | None:
        """An output socket as a Varying where its node reads a texture or attribute per hit or mixes such
        values linearly; None where the constant fold should decide (nothing varies, or the node is not one
        of those)."""
        node = out.node
        if self.world:
            if node.type == "TEX_ENVIRONMENT" and out.identifier == "Color":
                return self.environment_lookup(node, groups)
        elif node.type == "TEX_IMAGE" and out.identifier in {"Color", "Alpha"}:
            return self.image_lookup(node, out, groups)
        if self.world and node.type in {"VERTEX_COLOR", "ATTRIBUTE"}:
            return None
        if node.type == "VERTEX_COLOR" and out.identifier in {"Color", "Alpha"}:
            channel = "COLOR" if out.identifier == "Color" else "ALPHA"
            return Varying.lookup(Lookup("ATTRIBUTE", node.layer_name, channel=channel))
        if node.type == "ATTRIBUTE" and out.identifier in {"Color", "Alpha"} \
                and getattr(node, "attribute_type", "GEOMETRY") == "GEOMETRY":
            channel = "COLOR" if out.identifier == "Color" else "ALPHA"
            return Varying.lookup(Lookup("ATTRIBUTE", node.attribute_name, channel=channel))
        inputs = NodeInputs(self, node, groups)
        if node.type == "MIX_RGB" and node.blend_type in LINEAR_BLENDS and not node.use_clamp:
            t = self.clamped_factor(node.inputs["Fac"], groups)
            return linear_blend(node.blend_type, t, inputs.varying("Color1"), inputs.varying("Color2"))
        if node.type == "MIX" and node.data_type == "RGBA" and node.blend_type in LINEAR_BLENDS \
                and not node.clamp_result:
            t = self.factor_of_mix(node, groups)
            return linear_blend(node.blend_type, t, inputs.varying("A_Color"), inputs.varying("B_Color"))
        if node.type == "MIX" and node.data_type == "FLOAT":
            t = self.factor_of_mix(node, groups)
            return linear_blend("MIX", t, inputs.varying("A_Float", "VALUE"), inputs.varying("B_Float", "VALUE"))
        return None

    def factor_of_mix(self, node, groups: tuple):
        socket = next(s for s in node.inputs if s.identifier == "Factor_Float")
        if node.clamp_factor:
            return self.clamped_factor(socket, groups)
        return self.varying(socket, groups, "VALUE")

    def image_lookup(self, node, out, groups: tuple) -> Varying | None:
        """An Image Texture read per hit through its UV map and Mapping; None (its mean stands in, as
        stand_in_value says) without pixels or where its coordinates are not a UV map."""
        image = node.image
        mean = self.image_mean(image)
        if mean is None:
            return None
        coordinates = self.uv_coordinates(node.inputs["Vector"], groups)
        if coordinates is None:
            self.notes.add("unfolded", f"{_label(node)} (texture coordinates other than a UV map: its mean)")
            return None
        uv, mapping = coordinates
        if node.projection != "FLAT":
            self.notes.add("problems", f"{_label(node)}'s {node.projection.lower()} projection is read as flat")
        interpolation = node.interpolation
        if interpolation not in {"Closest", "Linear"}:
            self.notes.add("problems", f"{_label(node)}'s {interpolation} interpolation is read as linear")
            interpolation = "Linear"
        extension = getattr(node, "extension", "REPEAT")
        self.textures[image.name_full] = image
        rgba_mean = mean if out.identifier == "Color" else np.full(3, mean[3])
        return Varying.lookup(Lookup("IMAGE", image.name_full, uv, mapping, interpolation, extension,
                                     "COLOR" if out.identifier == "Color" else "ALPHA",
                                     mean=tuple(float(x) for x in rgba_mean[:3])))

    def environment_lookup(self, node, groups: tuple) -> Varying | None:
        """An equirectangular Environment Texture read per direction (world.py makes it the scene's
        environment), its Vector the view direction turned by Mapping nodes; None (its mean over the sphere
        stands in) without pixels or for another projection or coordinates."""
        mean = self.image_mean(node.image, environment=True)
        if mean is None:
            return None
        if getattr(node, "projection", "EQUIRECTANGULAR") != "EQUIRECTANGULAR":
            self.notes.add("unfolded", f"{_label(node)} ({node.projection.lower()} projection: its mean)")
            return None
        rotation = self.direction_rotation(node.inputs["Vector"], groups)
        if rotation is None:
            self.notes.add("unfolded", f"{_label(node)} (coordinates other than the view direction: its mean)")
            return None
        interpolation = node.interpolation if node.interpolation in {"Closest", "Linear"} else "Linear"
        if interpolation != node.interpolation:
            self.notes.add("problems", f"{_label(node)}'s {node.interpolation} interpolation is read as linear")
        self.textures[node.image.name_full] = node.image
        return Varying.lookup(Lookup("ENVIRONMENT", node.image.name_full, mapping=rotation,
                                     interpolation=interpolation, mean=tuple(float(x) for x in mean[:3])))

    def direction_rotation(self, socket, groups: tuple, depth: int = 0):
        """The rotation (3 x 3, as a tuple) that turns a world direction into an Environment Texture's Vector:
        unlinked, or a Texture Coordinate's Generated or Object output (the direction itself), through Mapping
        nodes (their rotation; a translation or unequal scale, which bend directions, noted and left out)."""
        src = self.source(socket, groups)
        if src is None:
            return tuple(map(tuple, np.eye(3)))
        kind, out, ctx = src
        if kind == "default" or depth > 16:
            return None
        node = out.node
        if node.type == "TEX_COORD" and out.identifier in {"Generated", "Object"}:
            return tuple(map(tuple, np.eye(3)))
        if node.type == "MAPPING" and node.vector_type in {"POINT", "TEXTURE", "VECTOR"}:
            inner = self.direction_rotation(node.inputs["Vector"], ctx, depth + 1)
            if inner is None:
                return None
            inputs = NodeInputs(self, node, ctx)
            scale = inputs.vector("Scale")
            if (node.vector_type != "VECTOR" and np.any(inputs.vector("Location") != 0)) \
                    or not np.allclose(scale, scale[0]) or scale[0] <= 0:
                self.notes.add("problems", f"{_label(node)}'s location and unequal scale are not applied to the "
                                           "environment's directions (its rotation is)")
            r = euler_xyz(inputs.vector("Rotation"))
            r = r.T if node.vector_type == "TEXTURE" else r
            return tuple(map(tuple, r @ np.asarray(inner)))
        return None

    def uv_coordinates(self, socket, groups: tuple, depth: int = 0):
        """(UV map name, mapping) of a texture's Vector input: unlinked, the active render UV map; a UV Map
        node's or Texture Coordinate's UV; through Mapping nodes (composed). None for anything else."""
        src = self.source(socket, groups)
        if src is None:
            return "", IDENTITY_MAPPING
        kind, out, ctx = src
        if kind == "default" or depth > 16:
            return None
        node = out.node
        if node.type == "UVMAP":
            return node.uv_map, IDENTITY_MAPPING
        if node.type == "TEX_COORD" and out.identifier == "UV":
            return "", IDENTITY_MAPPING
        if node.type == "MAPPING" and node.vector_type in {"POINT", "TEXTURE", "VECTOR"}:
            inner = self.uv_coordinates(node.inputs["Vector"], ctx, depth + 1)
            if inner is None:
                return None
            inputs = NodeInputs(self, node, ctx)
            location = inputs.vector("Location") if node.vector_type != "VECTOR" else np.zeros(3)
            m = mapping_matrix(node.vector_type, location, inputs.vector("Rotation"), inputs.vector("Scale"))
            return inner[0], compose_mapping(m, inner[1])
        return None

    # -- closures --------------------------------------------------------------------------------------------

    def closure(self, socket, groups: tuple = ()) -> Closure:
        """The closure a shader socket receives (nothing linked: none, black, as in Cycles)."""
        src = self.source(socket, groups)
        if src is None or src[0] == "default":
            return Closure()
        _, out, ctx = src
        if out.type != "SHADER":  # a colour or value linked into a shader socket emits it, as in Cycles
            value = self.output_value(out, ctx)
            return Closure(emission=convert(0.0 if value is None else value, out.type, "RGBA"))
        with self.step(out) as cut:
            return Closure() if cut else self.node_closure(out.node, ctx)

    def node_closure(self, node, groups: tuple) -> Closure:
        inputs = NodeInputs(self, node, groups)
        kind = node.type
        if kind == "BSDF_DIFFUSE":
            return Closure(albedo=inputs.varying("Color"))
        if kind == "BSDF_PRINCIPLED":
            return self.principled(node, inputs)
        if kind in {"EMISSION", "BACKGROUND"}:
            return Closure(emission=inputs.varying("Color") * inputs.varying("Strength", "VALUE"))
        if kind == "MIX_SHADER":
            fac = self.clamped_factor(node.inputs[0], groups)
            a, b = (self.closure(s, groups) for s in node.inputs if s.type == "SHADER")
            return a.scaled(1.0 - fac) + b.scaled(fac)
        if kind == "ADD_SHADER":
            a, b = (self.closure(s, groups) for s in node.inputs if s.type == "SHADER")
            return a + b
        if kind == "BSDF_TRANSPARENT":
            return Closure(transparent=inputs.colour("Color"))
        if kind == "HOLDOUT":
            return Closure(holdout=1.0)
        if kind in STAND_IN_BSDFS:
            self.notes.add("stand_ins", f"{STAND_IN_BSDFS[kind]} {_label(node)}")
            colour_socket = node.inputs.get("Color") or node.inputs.get("Base Color")
            return Closure(albedo=inputs.varying(colour_socket.name) if colour_socket else self.fallback.copy())
        self.notes.add("stand_ins", f"{_label(node)} ({kind}, no colour of its own: the viewport colour)")
        return Closure(albedo=self.fallback.copy())

    def principled(self, node, inputs) -> Closure:
        """Base Color as the albedo; its emission; Alpha below 1 that much Transparent BSDF (Cycles mixes the
        two by it); the layers warptrace does not model named as stood in."""
        colour_socket = compat.principled_emission_color(node)
        emission = inputs.varying(colour_socket.name) * inputs.varying("Emission Strength", "VALUE") \
            if colour_socket else np.zeros(3)
        layers = [layer for layer, names, absent in compat.PRINCIPLED_UNMODELLED
                  if layer != "alpha" and self._layer_on(node, inputs, names, absent)]
        if layers:
            self.notes.add("stand_ins", f"Principled BSDF {_label(node)}'s {', '.join(layers)}")
        opaque = Closure(albedo=inputs.varying("Base Color"), emission=emission)
        alpha = min(max(inputs.value("Alpha"), 0.0), 1.0) if node.inputs.get("Alpha") else 1.0
        if alpha >= 1.0:
            return opaque
        return opaque.scaled(alpha) + Closure(transparent=np.full(3, 1.0 - alpha))

    @staticmethod
    def _layer_on(node, inputs, names, absent) -> bool:
        name = next((n for n in names if n in node.inputs), None)
        return name is not None and abs(inputs.value(name) - absent) > 1e-6


class NodeInputs:
    """A node's inputs as constants, by name or position (shader_math's view of a node)."""

    def __init__(self, graph: ShaderGraph, node, groups: tuple):
        self.graph, self.node, self.groups = graph, node, groups

    def socket(self, key):
        node = self.node
        if isinstance(key, int):
            return node.inputs[key]
        return next((s for s in node.inputs if s.identifier == key), None) or node.inputs[key]

    def value(self, key) -> float:
        return float(self.graph.value(self.socket(key), self.groups, "VALUE"))

    def value_at(self, index: int) -> float:
        return self.value(index)

    def colour(self, key) -> np.ndarray:
        return np.asarray(self.graph.value(self.socket(key), self.groups, "RGBA"), np.float64)

    def vector(self, key) -> np.ndarray:
        return np.asarray(self.graph.value(self.socket(key), self.groups, "VECTOR"), np.float64)

    def varying(self, key, want: str = "RGBA") -> Varying:
        return self.graph.varying(self.socket(key), self.groups, want)


def default_of(socket):
    """An unlinked socket's own value: a float, or (3,) for a colour or vector (a colour's alpha dropped)."""
    value = getattr(socket, "default_value", None)
    if value is None:
        return 0.0
    try:
        return np.array(value[:3], np.float64)
    except TypeError:
        return float(value)


def convert(value, have: str, want: str):
    """A socket's value converted as Cycles converts between socket types (the module's docstring)."""
    if value is None:
        return None
    scalar = not isinstance(value, np.ndarray)
    if want == "VALUE":
        if scalar:
            return float(value)
        return float(value @ REC709_LUMINANCE) if have == "RGBA" else float(np.mean(value))
    if scalar:
        return np.full(3, float(value))
    return np.asarray(value, np.float64)


LINEAR_BLENDS = {"MIX", "ADD", "MULTIPLY"}
"""The Mix blend modes that stay sums of products of their inputs (Cycles' svm_mix)."""
IDENTITY_MAPPING = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def linear_blend(mode: str, t, c1: Varying, c2: Varying) -> Varying:
    """shader_math.blend's MIX, ADD and MULTIPLY for values that vary (the same formulas)."""
    if mode == "MIX":
        return c1 + (c2 - c1) * t
    if mode == "ADD":
        return c1 + c2 * t
    return c1 * ((1.0 - t) + c2 * t)


def euler_xyz(rotation: np.ndarray) -> np.ndarray:
    """Blender's XYZ Euler rotation: Rz Ry Rx."""
    cx, cy, cz = np.cos(rotation)
    sx, sy, sz = np.sin(rotation)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def mapping_matrix(vector_type: str, location, rotation, scale) -> np.ndarray:
    """(4, 4) the Mapping node's transform of a point, as Cycles' svm_mapping: Point T + R (S v); Texture its
    inverse, (R^T (v - T)) / S; Vector R (S v)."""
    r = euler_xyz(np.asarray(rotation, np.float64))
    s = np.asarray(scale, np.float64)
    m = np.eye(4)
    if vector_type == "TEXTURE":
        inv_s = np.where(s != 0.0, 1.0 / np.where(s != 0.0, s, 1.0), 0.0)
        m[:3, :3] = inv_s[:, None] * r.T
        m[:3, 3] = -m[:3, :3] @ np.asarray(location, np.float64)
    else:
        m[:3, :3] = r * s[None, :]
        m[:3, 3] = location
    return m


def compose_mapping(m: np.ndarray, inner: tuple) -> tuple:
    """The 2 x 3 map of (u, v, 1) after ``inner`` (2 x 3) and then ``m`` (4 x 4). The z that ``inner`` gives
    is taken as 0: exact for one Mapping after a UV map (whose z is 0), and for chains that rotate about z."""
    a = np.zeros((4, 3))
    a[:2] = np.asarray(inner, np.float64)
    a[3, 2] = 1.0  # (x, y, 0, 1) from (u, v, 1)
    out = (m @ a)[:2]
    return tuple(tuple(float(x) for x in row) for row in out)
