"""A binned-SAH BVH builder of our own, in numpy, for small CPU meshes, built level by level.

Warp's CPU SAH builder leaves trees that our traversal walks slower than a full binned SAH tree does
(docs/decisions.md: options.BvhOptions.own_sah_triangles). This builder is the textbook one (Wald, "On fast
Construction of SAH-based Bounding Volume Hierarchies", 2007): at each node the triangles' centroids go into BINS
bins along each axis, the plane between two bins with the lowest surface-area cost is the split, and a small node
becomes a leaf where splitting costs more than testing its triangles. All the nodes of one level are split at once,
as segments of one permutation of the triangles, with whole-array numpy: no loop over nodes.
"""

from __future__ import annotations

import numpy as np

from .bvh import EMPTY_BOX, STACK_SIZE, FlatBvh

BINS = 16
LEAF_MIN = 2
"""Nodes of at most this many triangles are always leaves."""
LEAF_MAX = 4
"""Nodes of at most this many become leaves where the SAH says so; larger ones always split."""
TRAVERSAL_COST = 1.0
"""The cost of visiting a node against that of testing one triangle, in the SAH."""


def half_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(hi - lo, 0.0)
    return d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0]


def segment_positions(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The positions start[s] .. start[s] + count[s] - 1 of every segment s, one after the other."""
    first = np.cumsum(count) - count
    return np.repeat(start, count) + np.arange(count.sum()) - np.repeat(first, count)


def best_splits(lo, hi, centre, seg_of, count, c_lo, extent):
    """Per segment: the SAH cost (sum of child half-areas times triangle counts; inf if no plane splits it),
    axis and plane (split after bin ``plane``) of its best split; and each triangle's bin along each axis."""
    segments = len(count)
    best = np.full(segments, np.inf)
    best_axis = np.zeros(segments, np.int64)
    best_plane = np.zeros(segments, np.int64)
    bins = np.empty((3, len(seg_of)), np.int64)
    for axis in range(3):
        span = extent[:, axis]
        scale = np.where(span > 0, BINS / np.where(span > 0, span, 1), 0)
        b = np.minimum(((centre[:, axis] - c_lo[seg_of, axis]) * scale[seg_of]).astype(np.int64), BINS - 1)
        bins[axis] = b
        key = seg_of * BINS + b
        counts = np.bincount(key, minlength=segments * BINS).reshape(segments, BINS)
        bin_lo = np.full((3, segments * BINS), np.inf, np.float32)
        bin_hi = np.full((3, segments * BINS), -np.inf, np.float32)
        for k in range(3):
            np.minimum.at(bin_lo[k], key, lo[:, k])
            np.maximum.at(bin_hi[k], key, hi[:, k])
        bin_lo = bin_lo.T.reshape(segments, BINS, 3)
        bin_hi = bin_hi.T.reshape(segments, BINS, 3)
        left_n = np.cumsum(counts, axis=1)[:, :-1]
        right_n = count[:, None] - left_n
        left_a = half_area(np.minimum.accumulate(bin_lo, axis=1), np.maximum.accumulate(bin_hi, axis=1))[:, :-1]
        right_a = half_area(np.minimum.accumulate(bin_lo[:, ::-1], axis=1)[:, ::-1],
                            np.maximum.accumulate(bin_hi[:, ::-1], axis=1)[:, ::-1])[:, 1:]
        cost = np.where((left_n > 0) & (right_n > 0), left_a * left_n + right_a * right_n, np.inf)
        plane = np.argmin(cost, axis=1)
        value = cost[np.arange(segments), plane]
        better = value < best
        best[better], best_axis[better], best_plane[better] = value[better], axis, plane[better]
    return best, best_axis, best_plane, bins


def build_sah(lo: np.ndarray, hi: np.ndarray) -> FlatBvh:
    """A BVH2 over the triangles' boxes (lo, hi) (N, 3), laid out as bvh.FlatBvh: node 0 the root, inner nodes
    level by level, leaves as slot ranges of ``leaf_triangles``; at most STACK_SIZE levels (nodes at the last
    one become leaves, however large)."""
    lo = np.asarray(lo, np.float32)
    hi = np.asarray(hi, np.float32)
    n = len(lo)
    centres = 0.5 * (lo + hi)
    perm = np.arange(n, dtype=np.int64)
    if n <= LEAF_MIN:  # the root is a leaf: one node whose second child is empty
        nodes = np.full((1, 3, 4), EMPTY_BOX, np.float32)
        nodes[0, :, 0], nodes[0, :, 1] = lo.min(axis=0), hi.max(axis=0)
        return FlatBvh(nodes, np.array([[-1, -1, n, 0]], np.int32), perm.astype(np.int32), 0)
    nodes = np.full((max(n - 1, 1), 3, 4), EMPTY_BOX, np.float32)  # a binary tree of n leaves has < n inner nodes
    children = np.zeros((max(n - 1, 1), 4), np.int64)
    # The segments of this level: perm[start:start + count], and their place in the parent (node, slot).
    start, count = np.array([0]), np.array([n])
    parent, slot = np.array([-1]), np.array([0])
    next_node = depth = 0
    while len(start):
        first = np.cumsum(count) - count
        seg_of = np.repeat(np.arange(len(start)), count)
        order = perm[segment_positions(start, count)]
        box_lo = np.minimum.reduceat(lo[order], first)
        box_hi = np.maximum.reduceat(hi[order], first)
        c = centres[order]
        c_lo = np.minimum.reduceat(c, first)
        cost, axis, plane, bins = best_splits(lo[order], hi[order], c, seg_of, count, c_lo,
                                              np.maximum.reduceat(c, first) - c_lo)
        split_cost = TRAVERSAL_COST + cost / np.maximum(half_area(box_lo, box_hi), 1e-30)
        leaf = (count <= LEAF_MIN) | ((count <= LEAF_MAX) & (count <= split_cost)) | (depth >= STACK_SIZE - 1)
        node = np.where(leaf, -1, next_node + np.cumsum(~leaf) - 1)
        next_node += int(np.count_nonzero(~leaf))
        # Each segment's box and reference in its parent: an inner node, or a leaf -(first slot) - 1 and count.
        has = parent >= 0
        p, s = parent[has], slot[has]
        nodes[p, :, 2 * s] = box_lo[has]
        nodes[p, :, 2 * s + 1] = box_hi[has]
        children[p, s] = np.where(leaf[has], -start[has] - 1, node[has])
        children[p, 2 + s] = np.where(leaf[has], count[has], 0)
        inner = np.flatnonzero(~leaf)
        if not len(inner):
            break
        # Split: the triangles left of the plane first, in their order; a segment no plane splits (all
        # centroids in one bin) is halved as it is ordered.
        rank = np.arange(len(order)) - np.repeat(first, count)
        right = bins[axis[seg_of], np.arange(len(order))] > plane[seg_of]
        right = np.where(~np.isfinite(cost[seg_of]), rank >= count[seg_of] // 2, right)
        moving = np.flatnonzero(~leaf[seg_of])
        moved = moving[np.argsort(seg_of[moving] * 2 + right[moving], kind="stable")]
        perm[segment_positions(start[inner], count[inner])] = order[moved]
        n_left = np.bincount(seg_of[moving], weights=~right[moving], minlength=len(start)).astype(np.int64)[inner]
        start = np.stack([start[inner], start[inner] + n_left], axis=1).ravel()
        count = np.stack([n_left, count[inner] - n_left], axis=1).ravel()
        parent = np.repeat(node[inner], 2)
        slot = np.tile([0, 1], len(inner))
        depth += 1
    return FlatBvh(nodes[:next_node].copy(), children[:next_node].astype(np.int32), perm.astype(np.int32), depth)
