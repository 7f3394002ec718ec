"""A binned-SAH BVH builder of our own, a Warp kernel, for small CPU meshes, built level by level.

Warp's CPU SAH builder leaves trees that our traversal walks slower than a full binned SAH tree does
(docs/decisions.md: options.BvhOptions.own_sah_triangles). This builder is the textbook one (Wald, "On fast
Construction of SAH-based Bounding Volume Hierarchies", 2007): at each node the triangles' centroids go into BINS
bins along each axis, the plane between two bins with the lowest surface-area cost is the split, and a small node
becomes a leaf where splitting costs more than testing its triangles. The nodes are split one level at a time, in
order, each node's triangles a segment of one permutation, partitioned in place (left of the plane first, in
their order); so inner nodes are numbered level by level, as bvh.FlatBvh lays them out.

One CPU thread runs the whole build in one launch (a compiled loop, which releases the GIL while it runs, so the
trees of several meshes build at once on the cores: geometry/upload.py). Areas are float32 and costs float64, as
in the numpy builder it replaced, whose trees it gives to the bit (docs/decisions.md).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..portable import portable_kernel
from .bvh import EMPTY_BOX, STACK_SIZE, FlatBvh, root_leaf

BINS = 16
LEAF_MIN = 2
"""Nodes of at most this many triangles are always leaves."""
LEAF_MAX = 4
"""Nodes of at most this many become leaves where the SAH says so; larger ones always split."""
TRAVERSAL_COST = 1.0
"""The cost of visiting a node against that of testing one triangle, in the SAH."""

_BINS = wp.constant(BINS)
_LEAF_MIN = wp.constant(LEAF_MIN)
_LEAF_MAX = wp.constant(LEAF_MAX)
_TRAVERSAL_COST = wp.constant(wp.float64(TRAVERSAL_COST))
_MAX_DEPTH = wp.constant(STACK_SIZE - 1)
"""Nodes at this depth become leaves, however large: the traversal's stack holds STACK_SIZE levels."""


@wp.func
def half_area(lo: wp.vec3, hi: wp.vec3) -> float:
    """Half the surface area of the box lo-hi; 0 for an empty box (lo above hi)."""
    d = wp.max(hi - lo, wp.vec3(0.0))
    return d[0] * d[1] + d[1] * d[2] + d[2] * d[0]


@wp.func
def centre_bin(lo: wp.vec3, hi: wp.vec3, axis: int, c_lo: float, scale: float) -> int:
    """The bin along ``axis`` of the centroid of the box lo-hi, in a node whose centroids start at ``c_lo``
    and span BINS / ``scale`` there."""
    c = 0.5 * (lo[axis] + hi[axis])
    return wp.min(int((c - c_lo) * scale), _BINS - 1)


@wp.func
def bin_scale(span: float) -> float:
    """Bins per unit length along an axis whose centroids span ``span`` (0 where they all lie in one plane)."""
    return wp.where(span > 0.0, float(_BINS) / span, 0.0)


@portable_kernel
def build_binned_sah(lo: wp.array(dtype=wp.vec3), hi: wp.array(dtype=wp.vec3), perm: wp.array(dtype=wp.int32),
                     nodes: wp.array3d(dtype=wp.float32), children: wp.array2d(dtype=wp.int32),
                     segments: wp.array3d(dtype=wp.int32), bin_lo: wp.array2d(dtype=wp.vec3),
                     bin_hi: wp.array2d(dtype=wp.vec3), bin_n: wp.array2d(dtype=wp.int32),
                     right_area: wp.array2d(dtype=wp.float32), scratch: wp.array(dtype=wp.int32),
                     result: wp.array(dtype=wp.int32)):
    """The whole tree, on one thread. ``perm`` starts as the identity and ends as the leaf slots' triangles;
    ``nodes`` (n - 1, 3, 4) start as EMPTY_BOX; ``segments`` (2, n, 4) holds a level's nodes and the next's
    (start, count, parent, slot in the parent); ``bin_*`` and ``right_area`` (3, BINS) and ``scratch`` (n) are
    working space; ``result`` gets the inner nodes made and the depth."""
    n = lo.shape[0]
    segments[0, 0, 0] = 0
    segments[0, 0, 1] = n
    segments[0, 0, 2] = -1
    segments[0, 0, 3] = 0
    level = int(0)
    level_size = int(1)
    next_node = int(0)
    depth = int(0)
    while level_size > 0:
        following = 1 - level
        following_size = int(0)
        for s in range(level_size):
            start = segments[level, s, 0]
            count = segments[level, s, 1]
            box_lo = wp.vec3(wp.inf)
            box_hi = wp.vec3(-wp.inf)
            c_lo = wp.vec3(wp.inf)
            c_hi = wp.vec3(-wp.inf)
            for i in range(start, start + count):
                t = perm[i]
                box_lo = wp.min(box_lo, lo[t])
                box_hi = wp.max(box_hi, hi[t])
                c = 0.5 * (lo[t] + hi[t])
                c_lo = wp.min(c_lo, c)
                c_hi = wp.max(c_hi, c)
            extent = c_hi - c_lo
            # The triangles' boxes and counts in each bin, along each axis.
            for axis in range(3):
                for b in range(_BINS):
                    bin_lo[axis, b] = wp.vec3(wp.inf)
                    bin_hi[axis, b] = wp.vec3(-wp.inf)
                    bin_n[axis, b] = 0
            for i in range(start, start + count):
                t = perm[i]
                for axis in range(3):
                    b = centre_bin(lo[t], hi[t], axis, c_lo[axis], bin_scale(extent[axis]))
                    bin_lo[axis, b] = wp.min(bin_lo[axis, b], lo[t])
                    bin_hi[axis, b] = wp.max(bin_hi[axis, b], hi[t])
                    bin_n[axis, b] = bin_n[axis, b] + 1
            # The best plane: after bin p, cost = area(left) * left count + area(right) * right count, the
            # first lowest along the first axis that has it; inf where no plane leaves triangles on both sides.
            best = wp.float64(wp.inf)
            best_axis = int(0)
            best_plane = int(0)
            for axis in range(3):
                r_lo = wp.vec3(wp.inf)
                r_hi = wp.vec3(-wp.inf)
                for k in range(_BINS - 1):
                    b = _BINS - 1 - k
                    r_lo = wp.min(r_lo, bin_lo[axis, b])
                    r_hi = wp.max(r_hi, bin_hi[axis, b])
                    right_area[axis, b - 1] = half_area(r_lo, r_hi)
                l_lo = wp.vec3(wp.inf)
                l_hi = wp.vec3(-wp.inf)
                left_n = int(0)
                for p in range(_BINS - 1):
                    l_lo = wp.min(l_lo, bin_lo[axis, p])
                    l_hi = wp.max(l_hi, bin_hi[axis, p])
                    left_n += bin_n[axis, p]
                    right_n = count - left_n
                    if left_n > 0 and right_n > 0:
                        cost = wp.float64(half_area(l_lo, l_hi)) * wp.float64(left_n) \
                            + wp.float64(right_area[axis, p]) * wp.float64(right_n)
                        if cost < best:
                            best = cost
                            best_axis = axis
                            best_plane = p
            split_cost = _TRAVERSAL_COST + best / wp.float64(wp.max(half_area(box_lo, box_hi), 1.0e-30))
            leaf = count <= _LEAF_MIN or (count <= _LEAF_MAX and wp.float64(count) <= split_cost) \
                or depth >= _MAX_DEPTH
            node = int(-1)
            if not leaf:
                node = next_node
                next_node += 1
            # The node's box and reference in its parent: an inner node, or a leaf -(first slot) - 1 and count.
            parent = segments[level, s, 2]
            if parent >= 0:
                slot = segments[level, s, 3]
                for axis in range(3):
                    nodes[parent, axis, 2 * slot] = box_lo[axis]
                    nodes[parent, axis, 2 * slot + 1] = box_hi[axis]
                children[parent, slot] = wp.where(leaf, -start - 1, node)
                children[parent, 2 + slot] = wp.where(leaf, count, 0)
            if not leaf:
                # Left of the plane first, in their order; a node that no plane splits (every centroid in one
                # bin) is halved as it is ordered.
                split = best < wp.float64(wp.inf)
                scale = bin_scale(extent[best_axis])
                kept = start
                moved = int(0)
                for i in range(start, start + count):
                    t = perm[i]
                    right = i - start >= count // 2
                    if split:
                        right = centre_bin(lo[t], hi[t], best_axis, c_lo[best_axis], scale) > best_plane
                    if right:
                        scratch[moved] = t
                        moved += 1
                    else:
                        perm[kept] = t
                        kept += 1
                for k in range(moved):
                    perm[kept + k] = scratch[k]
                n_left = kept - start
                segments[following, following_size, 0] = start
                segments[following, following_size, 1] = n_left
                segments[following, following_size, 2] = node
                segments[following, following_size, 3] = 0
                segments[following, following_size + 1, 0] = start + n_left
                segments[following, following_size + 1, 1] = count - n_left
                segments[following, following_size + 1, 2] = node
                segments[following, following_size + 1, 3] = 1
                following_size += 2
        if following_size == 0:
            break
        level = following
        level_size = following_size
        depth += 1
    result[0] = next_node
    result[1] = depth


def build_sah(lo, hi) -> FlatBvh:
    """A BVH2 over the triangles' boxes (lo, hi) ((N, 3) float32 arrays, numpy or Warp vec3 on the CPU), laid out
    as bvh.FlatBvh: node 0 the root, inner nodes level by level, leaves as slot ranges of ``leaf_triangles``; at
    most STACK_SIZE levels (nodes at the last one become leaves, however large)."""
    lo, hi = (box if isinstance(box, wp.array) else wp.array(np.ascontiguousarray(box, np.float32), dtype=wp.vec3,
                                                             device="cpu") for box in (lo, hi))
    n = lo.shape[0]
    if n <= LEAF_MIN:  # the root is a leaf: one node whose second child is empty
        lo_np, hi_np = lo.numpy(), hi.numpy()
        return root_leaf(lo_np.min(axis=0), hi_np.max(axis=0), 0, n, np.arange(n, dtype=np.int32))
    perm = wp.array(np.arange(n, dtype=np.int32), device="cpu")
    nodes = wp.array(np.full((n - 1, 3, 4), EMPTY_BOX, np.float32), device="cpu")  # < n inner nodes for n leaves
    children = wp.zeros((n - 1, 4), dtype=wp.int32, device="cpu")
    result = wp.zeros(2, dtype=wp.int32, device="cpu")
    wp.launch(build_binned_sah, 1, [lo, hi, perm, nodes, children, wp.empty((2, n, 4), dtype=wp.int32, device="cpu"),
                                    wp.empty((3, BINS), dtype=wp.vec3, device="cpu"),
                                    wp.empty((3, BINS), dtype=wp.vec3, device="cpu"),
                                    wp.empty((3, BINS), dtype=wp.int32, device="cpu"),
                                    wp.empty((3, BINS), dtype=wp.float32, device="cpu"),
                                    wp.empty(n, dtype=wp.int32, device="cpu"), result], device="cpu")
    made, depth = (int(v) for v in result.numpy())
    return FlatBvh(nodes.numpy()[:made].copy(), children.numpy()[:made].copy(), perm.numpy(), depth)
