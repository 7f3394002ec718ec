"""Values that vary over a surface: sums of terms, each a constant colour times a product of lookups (an image
at the hit's UV, a colour attribute at the hit), which is what the kernels evaluate per hit (kernels.scene
.Textures). The linear parts of a node graph stay exact in this form: a Mix by a texture is A + f (B - A), a
Multiply is a product, a Mix Shader weighs its two closures by f and 1 - f, a Strength scales. What is not
linear in a lookup (a Color Ramp, a Math power, Hue/Saturation on a texture) is folded with the lookup's mean
by shader_graph.py, with a note.

A :class:`Varying` with no lookups is a constant; its :meth:`mean` (each lookup replaced by its mean) is what
lights are chosen by and what a constant-only consumer (the world, a light's node tree) reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_TERMS = 64
"""Terms one value may have (products of mixes multiply them); past this the value is its mean, with a note,
so that a pathological graph cannot make the kernel's loop long."""


@dataclass(frozen=True)
class Lookup:
    """One factor: an image through a UV map (and an affine Mapping), or a colour attribute; read as its colour,
    its alpha or its colour's luminance; clamped to [0, 1] or not."""

    source: str
    """'IMAGE' or 'ATTRIBUTE'."""
    name: str
    """The image's ``name_full``, or the attribute's name ('' the mesh's active render colour attribute)."""
    uv: str = ""
    """The UV map's name ('' the mesh's active render UV map)."""
    mapping: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    """(u, v, 1) to the image's (x, y)."""
    interpolation: str = "Linear"
    extension: str = "REPEAT"
    channel: str = "COLOR"
    clamp: bool = False
    mean: tuple = (1.0, 1.0, 1.0)
    """Its mean over the surface (an image's mean, in this channel; 1 for an attribute, which only meshes
    know). Not part of the lookup's identity."""

    def __hash__(self):
        return hash(self.key())

    def __eq__(self, other):
        return isinstance(other, Lookup) and self.key() == other.key()

    def key(self) -> tuple:
        return (self.source, self.name, self.uv, self.mapping, self.interpolation, self.extension, self.channel,
                self.clamp)


class Varying:
    """Σ weight × Π lookups; weights (3,) float64 colours. Immutable: every operation makes a new one."""

    __slots__ = ("terms",)

    def __init__(self, terms: dict | None = None):
        self.terms: dict = terms or {}

    @staticmethod
    def constant(value) -> "Varying":
        c = np.broadcast_to(np.asarray(value, np.float64), (3,)).copy()
        return Varying({(): c})

    @staticmethod
    def lookup(lookup: Lookup) -> "Varying":
        return Varying({(lookup,): np.ones(3)})

    @property
    def is_constant(self) -> bool:
        return all(not factors for factors in self.terms)

    @property
    def lookups(self) -> set:
        return {f for factors in self.terms for f in factors}

    def mean(self) -> np.ndarray:
        """(3,) the value with each lookup replaced by its mean."""
        total = np.zeros(3)
        for factors, w in self.terms.items():
            m = w.copy()
            for f in factors:
                m = m * np.asarray(f.mean, np.float64)
            total = total + m
        return total

    def __add__(self, other) -> "Varying":
        other = as_varying(other)
        terms = {k: v.copy() for k, v in self.terms.items()}
        for k, v in other.terms.items():
            terms[k] = terms[k] + v if k in terms else v.copy()
        return Varying(terms)

    __radd__ = __add__

    def __neg__(self) -> "Varying":
        return Varying({k: -v for k, v in self.terms.items()})

    def __sub__(self, other) -> "Varying":
        return self + (-as_varying(other))

    def __rsub__(self, other) -> "Varying":
        return as_varying(other) - self

    def __mul__(self, other) -> "Varying":
        other = as_varying(other)
        terms: dict = {}
        for ka, va in self.terms.items():
            for kb, vb in other.terms.items():
                k = tuple(sorted(ka + kb, key=Lookup.key))
                terms[k] = terms[k] + va * vb if k in terms else va * vb
        return Varying(terms)

    __rmul__ = __mul__

    def too_long(self) -> bool:
        return len(self.terms) > MAX_TERMS


def as_varying(value) -> Varying:
    return value if isinstance(value, Varying) else Varying.constant(value)


def as_value(v: Varying, luminance: np.ndarray) -> Varying | None:
    """A colour read as a value (Cycles: its luminance) where that stays a sum of lookups: a constant, or grey
    weights times one colour lookup (whose channel becomes 'LUMINANCE'); None otherwise (the caller folds)."""
    if v.is_constant:
        return Varying.constant(float(v.mean() @ luminance))
    terms: dict = {}
    for factors, w in v.terms.items():
        if not factors:
            terms[()] = np.full(3, float(w @ luminance))
            continue
        if len(factors) != 1 or not np.allclose(w, w[0]) or factors[0].channel != "COLOR":
            return None
        f = factors[0]
        lum = Lookup(f.source, f.name, f.uv, f.mapping, f.interpolation, f.extension, "LUMINANCE", f.clamp,
                     tuple([float(np.asarray(f.mean) @ luminance)] * 3))
        terms[(lum,)] = np.full(3, float(w[0]))
    return Varying(terms)


def clamped(v: Varying) -> Varying | None:
    """``v`` clamped to [0, 1]: a constant's value clamped, or one lookup (weight 1) flagged to clamp; None
    where a sum cannot be clamped term by term (the caller folds)."""
    if v.is_constant:
        return Varying.constant(np.clip(v.mean(), 0.0, 1.0))
    if len(v.terms) == 1:
        (factors, w), = v.terms.items()
        if len(factors) == 1 and np.allclose(w, 1.0):
            f = factors[0]
            return Varying.lookup(Lookup(f.source, f.name, f.uv, f.mapping, f.interpolation, f.extension, f.channel,
                                         True, tuple(np.clip(f.mean, 0.0, 1.0))))
    return None
