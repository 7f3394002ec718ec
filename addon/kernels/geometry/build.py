"""Which tree each mesh gets, by the device's :class:`~addon.kernels.options.BvhOptions`: our own binned-SAH
tree (sah.py) for mid-sized meshes, Warp's builders (warp_bvh.py) otherwise, large meshes built in two halves
at once where there are two cores, each tree binary or collapsed to a BVH4 (bvh.py)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from ..options import BvhOptions
from ..runtime import cpu_threads
from .bounds import point_bounds
from .bvh import FlatBvh, TreeTooDeep, WideBvh, collapse, join
from .sah import build_sah
from .warp_bvh import build_bvh, triangle_bounds


def own_sah_choice(triangle_counts, priority, options: BvhOptions) -> list[bool]:
    """Which of one render's meshes (their ``triangle_counts``) get our own SAH tree: those in the options'
    range, taken in order of ``priority`` (highest first; ties in the given order) while their triangles in all
    stay within ``options.own_sah_budget``, so that a scene of many mid-sized unique meshes does not spend
    seconds on trees (docs/decisions.md)."""
    chosen = [False] * len(triangle_counts)
    spent = 0
    for i in np.argsort(-np.asarray(priority, np.float64), kind="stable"):
        n = int(triangle_counts[i])
        if options.uses_own_sah(n) and (options.own_sah_budget <= 0 or spent + n <= options.own_sah_budget):
            chosen[i] = True
            spent += n
    return chosen


def mesh_bvh(points: wp.array, indices: wp.array, options: BvhOptions, own_sah: bool) -> FlatBvh | WideBvh:
    """A mesh's BVH (``indices``: three per triangle into ``points``), binary or, with ``options.wide``,
    collapsed to a BVH4: our own SAH tree where ``own_sah`` (:func:`own_sah_choice` decides it for a scene's
    meshes); large meshes built in two halves at once where ``options.build_in_halves``; otherwise Warp's
    ``options.builder`` with leaves of ``options.leaf_size``. A Warp tree deeper than the traversal's stack is
    built again by Warp's SAH builder, which stops splitting in time."""
    n = indices.shape[0] // 3
    leaf = options.leaf_size(n)
    if own_sah:
        tree = build_sah(*triangle_bounds(points, indices))  # CPU meshes only (options.BvhOptions)
    elif options.build_in_halves and n > options.small_mesh_triangles and cpu_threads() > 1:
        try:
            return build_bvh_in_halves(points, indices.numpy().reshape(-1, 3), options.builder(n), leaf,
                                       options.wide)
        except TreeTooDeep:  # cuBQL went deeper than the stack: SAH stops splitting in time
            tree = build_bvh(points, indices, "sah", leaf)
    else:
        try:
            tree = build_bvh(points, indices, options.builder(n), leaf)
        except TreeTooDeep:
            tree = build_bvh(points, indices, "sah", leaf)
    # Every tree here fits the binary stack, so its collapse fits the wide one.
    return collapse(tree) if options.wide else tree


def build_bvh_in_halves(points: wp.array, triangles: np.ndarray, builder: str | None, leaf_size: int | None,
                        wide: bool) -> FlatBvh | WideBvh:
    """A CPU mesh's BVH built as two halves at once, on two threads (Warp's builders release the GIL), then
    joined under one root: the triangles split at the median of their centroids along the mesh's longest
    axis, each half built by ``builder`` and laid out (and, if ``wide``, collapsed) on its own thread. Warp's
    builders are single-threaded, so the builds take about half as long on two cores (docs/decisions.md).
    Fewer than two triangles are built whole."""
    if len(triangles) < 2:
        tree = build_bvh(points, wp.array(triangles.reshape(-1), dtype=wp.int32, device=points.device), builder,
                         leaf_size)
        return collapse(tree) if wide else tree
    v = points.numpy()
    lo, hi = point_bounds(v)
    axis = int(np.argmax(hi - lo))
    x = v[:, axis]
    centre = x[triangles[:, 0]] + x[triangles[:, 1]] + x[triangles[:, 2]]
    below = centre < np.partition(centre, len(centre) // 2)[len(centre) // 2]
    if not 0 < np.count_nonzero(below) < len(below):  # all centroids alike: halves by index
        below = np.arange(len(below)) < len(below) // 2
    halves = [np.flatnonzero(below), np.flatnonzero(~below)]

    def build(ids: np.ndarray):
        half = np.take(triangles, ids, axis=0)  # take: several times faster than triangles[ids] for rows
        part = wp.array(half.reshape(-1), dtype=wp.int32, device=points.device, copy=False)
        tree = build_bvh(points, part, builder, leaf_size)
        tree.leaf_triangles = ids[tree.leaf_triangles].astype(np.int32)  # the mesh's numbering
        return collapse(tree) if wide else tree

    with ThreadPoolExecutor(2) as pool:
        return join(*pool.map(build, halves))
