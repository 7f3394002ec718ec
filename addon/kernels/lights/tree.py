"""A light tree: which emitter next-event estimation samples, chosen by its likely contribution at the
shading point, in O(log n) (Conty Estevez and Kulla, "Importance Sampling of Many Lights with Adaptive Tree
Splitting", HPG 2018; Cycles samples its lights the same way since 3.5).

The emitters of the light distribution (emissive triangles and light objects but suns) are the leaves of a
binary tree. Each node bounds its emitters by a box (and the sphere about the box's centre through its corners)
and carries their summed intensity Φ (power times the irradiance per unit power at unit distance,
power.irradiance_per_power, so that a triangle and a point light of the same effect weigh the same). Sampling
walks from the root to one leaf: at each node it goes to a child with probability proportional to the child's
importance at the shading point p (shading normal n):

    I = Φ cos⁺(θ_i - θ_u) (1/d_near² + 1/d_far²) / 2,

θ_i the angle between n and the direction to the box's centre, θ_u the half-angle its sphere subtends (θ_i -
θ_u is taken as 0 inside the sphere), d_near the distance from p to the box (floored at NEAR_FLOOR times the
radius, so that a point inside a box does not make it infinitely important) and d_far to its farthest corner:
an emitter of the node lies between the two, and their mean of 1/d² tells near from far nodes where the
distance to the centre alone does not (on blend_scenes/bench/many_lights, direct light only, it halved the
relMSE of the centre's 1/d²). ``cos⁺`` is 0 only where the whole sphere lies below p's
tangent plane, where none of its emitters can light p: so the estimate stays unbiased (every emitter that can
contribute keeps a probability above 0). The emitter side's orientation is not bounded (emission is
two-sided; one-sided area lights are over-estimated, never under).

Distant emitters (suns) have a direction but no position to bound, so they are not leaves: they stand beside
the root, as in Cycles. The first choice is between the local emitters, of importance I(root), and each sun,
of importance Φ cos⁺(θ_i - θ_u), Φ its irradiance and θ_u its half-angle; both are irradiances, in the same
units. A sun below the horizon of p (its whole disk) is never picked.

The pmf of the leaf is the product of the branch probabilities (times the local emitters' share of the first
choice where there are suns); ``pmf_light_tree`` recomputes it bottom-up for
the point a BSDF ray came from, so that MIS weighs hits of emitters with the very density next-event estimation
used. The tree is built on the host by whole-array numpy: leaves in Morton order of their centres, paired with
their neighbours level by level (a node left over at an odd level moves up unpaired), so a subtree covers a
compact region of space.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..geometry.bounds import point_bounds
from ..scene import LIGHT_KINDS, Scene
from .light_objects import light_bounds
from .power import LightSelection, irradiance_per_power

MORTON_BITS = 10
"""Bits per axis of the Morton codes that order the leaves (a 1024³ grid over the emitters' centres)."""


@dataclass
class LightTreeArrays:
    """The tree on the host. Nodes [0, E) are the leaves, in Morton order; the root is ``root``."""

    lower: np.ndarray
    upper: np.ndarray
    """(N, 3) float32 corners of each node's box."""
    radius: np.ndarray
    """(N,) float32 radius of the sphere about the box's centre through its corners (padded)."""
    intensity: np.ndarray
    """(N,) float32 summed Φ of the node's emitters."""
    children: np.ndarray
    """(N, 2) int32 children of an inner node; a leaf holds (-1 - entry, -1)."""
    parent: np.ndarray
    """(N,) int32 (-1 at the root)."""
    entry_leaf: np.ndarray
    """(E,) int32 the leaf of each entry of the distribution; -1: never sampled; -2 - k: distant emitter k."""
    root: int
    distant: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), np.float32))
    """(K, 4) float32 the distant emitters (suns): unit direction towards each, and its Φ (irradiance)."""
    distant_cone: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    """(K, 2) float32 cosine and sine of each distant emitter's half-angle (1, 0 for a sun of angle 0)."""
    distant_entry: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    """(K,) int32 the entry of each distant emitter."""


def morton_codes(points: np.ndarray) -> np.ndarray:
    """30-bit Morton codes of (N, 3) points, quantized over their bounding box."""
    lo, hi = point_bounds(points)
    q = (points - lo) / np.maximum(hi - lo, 1e-30)
    q = np.clip((q * (1 << MORTON_BITS)).astype(np.int64), 0, (1 << MORTON_BITS) - 1)
    code = np.zeros(len(points), np.int64)
    for bit in range(MORTON_BITS):
        for axis in range(3):
            code |= ((q[:, axis] >> bit) & 1) << (3 * bit + (2 - axis))
    return code


def build_light_tree(lowers: np.ndarray, uppers: np.ndarray, intensity: np.ndarray,
                     directions: np.ndarray | None = None, cos_half: np.ndarray | None = None) -> LightTreeArrays:
    """The tree over entries with boxes (E, 3) ``lowers``/``uppers`` and Φ ``intensity`` (E,); entries of
    Φ <= 0 are left out (never sampled, pmf 0). Entries with a finite row of ``directions`` (E, 3), the unit
    direction towards them, are distant emitters (suns, of half-angle cosine ``cos_half``): they have no box,
    and they stand beside the tree's root (see the module's docstring)."""
    intensity = np.asarray(intensity, np.float64)
    entry_leaf = np.full(len(intensity), -1, np.int32)
    far = np.zeros(len(intensity), bool) if directions is None else np.isfinite(directions).all(axis=1)
    distant = np.flatnonzero(far & (intensity > 0))
    entry_leaf[distant] = -2 - np.arange(len(distant), dtype=np.int32)
    far_arrays = {}
    if len(distant):
        c = np.clip(np.asarray(cos_half, np.float64)[distant], -1.0, 1.0)
        far_arrays = dict(distant=np.c_[directions[distant], intensity[distant]].astype(np.float32),
                          distant_cone=np.c_[c, np.sqrt(1.0 - c * c)].astype(np.float32),
                          distant_entry=distant.astype(np.int32))
    entries = np.flatnonzero(~far & (intensity > 0))
    if len(entries) == 0:
        return LightTreeArrays(np.zeros((1, 3), np.float32), np.zeros((1, 3), np.float32), np.zeros(1, np.float32),
                               np.zeros(1, np.float32),
                               np.array([[-1, -1]], np.int32), np.array([-1], np.int32), entry_leaf, 0, **far_arrays)
    lo = np.asarray(lowers, np.float64)[entries]
    hi = np.asarray(uppers, np.float64)[entries]
    order = np.argsort(morton_codes(0.5 * (lo + hi)), kind="stable")
    e = len(entries)
    n = 2 * e - 1  # every pairing of two nodes makes one more
    node_lo, node_hi = np.empty((n, 3)), np.empty((n, 3))
    node_phi = np.empty(n)
    children = np.full((n, 2), -1, np.int32)
    parent = np.full(n, -1, np.int32)
    node_lo[:e], node_hi[:e], node_phi[:e] = lo[order], hi[order], intensity[entries][order]
    children[:e, 0] = -1 - entries[order]
    entry_leaf[entries[order]] = np.arange(e, dtype=np.int32)
    level = np.arange(e)
    next_id = e
    while len(level) > 1:
        m = len(level) // 2
        a, b = level[0:2 * m:2], level[1:2 * m:2]
        ids = np.arange(next_id, next_id + m)
        node_lo[ids] = np.minimum(node_lo[a], node_lo[b])
        node_hi[ids] = np.maximum(node_hi[a], node_hi[b])
        node_phi[ids] = node_phi[a] + node_phi[b]
        children[ids] = np.c_[a, b]
        parent[a] = parent[b] = ids
        next_id += m
        level = np.concatenate([ids, level[2 * m:]])
    centre = 0.5 * (node_lo + node_hi)
    radius = 0.5 * np.linalg.norm(node_hi - node_lo, axis=1)
    # Padded so that float32 rounding of the centre never leaves a corner outside the sphere.
    radius = radius * (1 + 1e-5) + 1e-6 * (np.abs(centre).max(axis=1) + 1e-30)
    # The box in float32, rounded outwards.
    lower = np.nextafter(node_lo.astype(np.float32), np.float32(-np.inf))
    upper = np.nextafter(node_hi.astype(np.float32), np.float32(np.inf))
    return LightTreeArrays(lower, upper, radius.astype(np.float32), node_phi.astype(np.float32), children, parent,
                           entry_leaf, int(level[0]), **far_arrays)


def scene_light_tree(scene: Scene, selection: LightSelection, sun_area: float, use_tree: bool) -> LightTreeArrays:
    """The light tree over the entries of ``selection``: emissive triangles bounded by their boxes, light
    objects by ``light_bounds``, suns as distant emitters, each weighing its pmf times its irradiance per unit
    power (power.irradiance_per_power). A one-node placeholder where the scene does not use it."""
    if not use_tree or selection.count == 0:
        return build_light_tree(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    v = scene.vertices[scene.triangles[selection.triangles]].astype(np.float64)
    lowers, uppers = [v.min(axis=1)], [v.max(axis=1)]
    pmf = [selection.triangle_pmf[selection.triangles].astype(np.float64)]
    directions = [np.full((len(selection.triangles), 3), np.nan)]
    cos_half = [np.ones(len(selection.triangles))]
    L = scene.lights
    if not selection.split_objects and len(L):
        lo, hi = light_bounds(L, np.arange(len(L)))
        lowers.append(lo)
        uppers.append(hi)
        pmf.append(selection.object_pmf.astype(np.float64))
        # Suns are distant emitters: the direction towards them (their Φ: an irradiance).
        sun = L.kind == LIGHT_KINDS["SUN"]
        directions.append(np.where(sun[:, None], -L.direction.astype(np.float64), np.nan))
        cos_half.append(1.0 - L.one_minus_cos_half.astype(np.float64))
    phi = np.concatenate(pmf) * irradiance_per_power(selection, scene, sun_area)
    return build_light_tree(np.concatenate(lowers), np.concatenate(uppers), phi,
                            np.concatenate(directions), np.concatenate(cos_half))


NEAR_FLOOR = wp.constant(0.01)
"""d_near² is at least this times the radius² of the node's sphere."""


@wp.struct
class LightTree:
    """The tree on the device (LightTreeArrays): per node (lower corner, Φ) and (upper corner, radius)."""

    lower: wp.array(dtype=wp.vec4)
    upper: wp.array(dtype=wp.vec4)
    children: wp.array(dtype=wp.vec2i)
    parent: wp.array(dtype=wp.int32)
    entry_leaf: wp.array(dtype=wp.int32)
    root: int
    distant: wp.array(dtype=wp.vec4)
    distant_cone: wp.array(dtype=wp.vec2)
    distant_entry: wp.array(dtype=wp.int32)
    num_distant: int


@wp.struct
class TreePick:
    entry: int
    """Index into the light distribution, -1 when no emitter can light the point."""
    pmf: float


@wp.func
def cos_bound(cos_i: float, cos_u: float, sin_u: float) -> float:
    """cos⁺(θ_i - θ_u): the largest cosine with the normal of a direction within θ_u of one at θ_i from it (1
    where θ_i <= θ_u). cos(θ_i - θ_u) = cos θ_i cos θ_u + sin θ_i sin θ_u."""
    if cos_i >= cos_u:
        return 1.0
    return wp.max(cos_i * cos_u + wp.sqrt(wp.max(1.0 - cos_i * cos_i, 0.0)) * sin_u, 0.0)


@wp.func
def node_importance(tree: LightTree, node: int, p: wp.vec3, n: wp.vec3) -> float:
    """I = Φ cos⁺(θ_i - θ_u) (1/d_near² + 1/d_far²) / 2 of the node seen from p (normal n); see the
    module's docstring."""
    lo4 = tree.lower[node]
    hi4 = tree.upper[node]
    lo = wp.vec3(lo4[0], lo4[1], lo4[2])
    hi = wp.vec3(hi4[0], hi4[1], hi4[2])
    r2 = hi4[3] * hi4[3]
    to = 0.5 * (lo + hi) - p
    d2 = wp.dot(to, to)
    cos_b = float(1.0)
    if d2 > r2:
        inv_d = 1.0 / wp.sqrt(d2)
        cos_i = wp.dot(n, to) * inv_d
        sin_u2 = r2 / d2
        cos_b = cos_bound(cos_i, wp.sqrt(1.0 - sin_u2), wp.sqrt(sin_u2))
        if cos_b <= 0.0:
            return 0.0
    # 1/d² between its bounds over the box: nearest point (floored) and farthest corner, averaged.
    near = wp.vec3(wp.clamp(p[0], lo[0], hi[0]), wp.clamp(p[1], lo[1], hi[1]), wp.clamp(p[2], lo[2], hi[2])) - p
    far = wp.vec3(wp.max(p[0] - lo[0], hi[0] - p[0]), wp.max(p[1] - lo[1], hi[1] - p[1]),
                  wp.max(p[2] - lo[2], hi[2] - p[2]))
    d2_near = wp.max(wp.dot(near, near), NEAR_FLOOR * r2)
    d2_far = wp.max(wp.dot(far, far), 1.0e-30)
    return lo4[3] * cos_b * 0.5 * (1.0 / d2_near + 1.0 / d2_far)


@wp.func
def distant_importance(tree: LightTree, k: int, n: wp.vec3) -> float:
    """I = Φ cos⁺(θ_i - θ_u) of distant emitter k: its irradiance on a surface of normal n, at most."""
    d = tree.distant[k]
    cone = tree.distant_cone[k]
    return d[3] * cos_bound(wp.dot(n, wp.vec3(d[0], d[1], d[2])), cone[0], cone[1])


@wp.func
def local_share(tree: LightTree, p: wp.vec3, n: wp.vec3) -> wp.vec2:
    """(importance of the tree's root, that plus every distant emitter's): the first choice, between the
    local emitters and each distant one, is in proportion to these."""
    local = float(0.0)
    if tree.lower[tree.root][3] > 0.0:
        local = node_importance(tree, tree.root, p, n)
    total = local
    for k in range(tree.num_distant):
        total += distant_importance(tree, k, n)
    return wp.vec2(local, total)


@wp.func
def sample_light_tree(tree: LightTree, p: wp.vec3, n: wp.vec3, u: float) -> TreePick:
    """One entry: first the local emitters or one distant emitter, by importance; then, for the local ones,
    root to leaf, each branch taken with probability proportional to its importance. ``u`` is rescaled after
    each choice so that it stays uniform for the next."""
    pick = TreePick()
    pick.entry = -1
    pick.pmf = 0.0
    pmf = float(1.0)
    if tree.num_distant > 0:
        share = local_share(tree, p, n)
        if share[1] <= 0.0:
            return pick
        x = u * share[1]
        if x >= share[0]:
            # A distant emitter: the one whose interval of importance x falls in (the last one of importance
            # above 0 where rounding carries x past the end).
            x = x - share[0]
            for k in range(tree.num_distant):
                w = distant_importance(tree, k, n)
                if w > 0.0:
                    pick.entry = tree.distant_entry[k]
                    pick.pmf = w / share[1]
                    if x < w:
                        return pick
                    x = x - w
            return pick
        pmf = share[0] / share[1]
        u = wp.min(x / share[0], 0.99999994)
    node = tree.root
    ch = tree.children[node]
    while ch[0] >= 0:
        a = node_importance(tree, ch[0], p, n)
        b = node_importance(tree, ch[1], p, n)
        total = a + b
        if total <= 0.0:
            return pick
        pa = a / total
        if u < pa:
            node = ch[0]
            pmf = pmf * pa
            u = u / pa
        else:
            node = ch[1]
            pmf = pmf * (b / total)
            u = (u - pa) / (1.0 - pa)
        u = wp.min(u, 0.99999994)
        ch = tree.children[node]
    pick.entry = -1 - ch[0]
    pick.pmf = pmf
    return pick


@wp.func
def pmf_light_tree(tree: LightTree, p: wp.vec3, n: wp.vec3, entry: int) -> float:
    """Probability that ``sample_light_tree`` from p (normal n) returns ``entry``: the twin of sampling,
    leaf to root."""
    if entry < 0:
        return 0.0
    node = tree.entry_leaf[entry]
    if node == -1:
        return 0.0
    pmf = float(1.0)
    if tree.num_distant > 0:
        share = local_share(tree, p, n)
        if share[1] <= 0.0:
            return 0.0
        if node < -1:
            return distant_importance(tree, -2 - node, n) / share[1]
        pmf = share[0] / share[1]
    while node != tree.root:
        up = tree.parent[node]
        ch = tree.children[up]
        a = node_importance(tree, ch[0], p, n)
        b = node_importance(tree, ch[1], p, n)
        mine = wp.where(ch[0] == node, a, b)
        if mine <= 0.0:
            return 0.0
        pmf = pmf * (mine / (a + b))
        node = up
    return pmf

