"""Warp's BVH builders, read back into the layout our traversal reads (bvh.py): Warp builds the tree, we lay it
out.

Warp's builders are fast native code (SAH on the CPU; LBVH or cuBQL on a GPU), but its traversal
(``mesh_query_ray``) reads each child's box from two arrays, looks each triangle up through two index arrays,
and recomputes the watertight test's per-ray constants for every triangle. So the tree Warp builds is read
back from Warp's native ``struct BVH`` (``warp/native/bvh.h`` of the pinned Warp 1.19: nodes are two 16-byte
halves, lower and upper, each three floats and a 31-bit index with a leaf bit) and laid out as a
:class:`~.bvh.FlatBvh`.

The read is checked, so that a Warp whose layout differs fails loudly instead of losing hits: every triangle
sits in exactly one leaf, every child box lies inside its parent's, and the tree fits the traversal's stack.
"""

from __future__ import annotations

import ctypes

import numpy as np
import warp as wp

from ..portable import portable_kernel
from ..runtime import init_warp
from .bvh import NODE, STACK_SIZE, FlatBvh, TreeTooDeep, root_leaf

LAYOUT_ERROR = "Warp's BVH is not in the layout warptrace reads (warp-lang 1.19.0 is the one it pins)"


class _NativeBvh(ctypes.Structure):
    """Warp 1.19's ``struct BVH`` as far as ``constructor_type``."""

    _fields_ = [("node_lowers", ctypes.c_uint64), ("node_uppers", ctypes.c_uint64),
                ("node_parents", ctypes.c_uint64), ("node_counts", ctypes.c_uint64),
                ("primitive_indices", ctypes.c_uint64), ("max_depth", ctypes.c_int), ("max_nodes", ctypes.c_int),
                ("num_nodes", ctypes.c_int), ("num_leaf_nodes", ctypes.c_int), ("root", ctypes.c_uint64),
                ("item_lowers", ctypes.c_uint64), ("item_uppers", ctypes.c_uint64), ("item_groups", ctypes.c_uint64),
                ("num_items", ctypes.c_int), ("leaf_size", ctypes.c_int), ("constructor_type", ctypes.c_int)]


LBVH = 2
"""``constructor_type`` of Warp's GPU LBVH builder, which leaves ``num_nodes`` and ``max_depth`` unset."""


def _read(ptr: int, dtype, count: int, device: str) -> np.ndarray:
    """``count`` elements at ``ptr`` (host or device memory), copied into numpy (Warp frees them with the
    BVH)."""
    n_bytes = count * np.dtype(dtype).itemsize
    raw = wp.array(ptr=ptr, dtype=wp.uint8, shape=(n_bytes,), device=device, copy=False)
    return (raw.numpy().copy() if raw.device.is_cpu else raw.numpy()).view(dtype)


@portable_kernel
def triangle_boxes(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                   lowers: wp.array(dtype=wp.vec3), uppers: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    a = points[indices[3 * i]]
    b = points[indices[3 * i + 1]]
    c = points[indices[3 * i + 2]]
    lowers[i] = wp.min(wp.min(a, b), c)
    uppers[i] = wp.max(wp.max(a, b), c)


@portable_kernel
def layout_inner_nodes(lower: wp.array2d(dtype=wp.float32), upper: wp.array2d(dtype=wp.float32),
                       inner: wp.array(dtype=wp.int32), first: wp.array(dtype=wp.int32),
                       last: wp.array(dtype=wp.int32), ref: wp.array(dtype=wp.int32),
                       count: wp.array(dtype=wp.int32), nodes: wp.array(dtype=NODE),
                       children: wp.array(dtype=wp.vec4i)):
    """Inner node i of the laid-out tree from Warp's node ``inner[i]``: its two children's boxes (``lower``,
    ``upper``: Warp's node halves as floats, the fourth column unused) and their new references and counts
    (``first``, ``last``: Warp's child fields; ``ref``, ``count``: each Warp node's reference and count)."""
    i = wp.tid()
    p = inner[i]
    left = first[p]
    right = last[p]
    m = NODE()
    for axis in range(3):
        m[axis, 0] = lower[left, axis]
        m[axis, 1] = upper[left, axis]
        m[axis, 2] = lower[right, axis]
        m[axis, 3] = upper[right, axis]
    nodes[i] = m
    children[i] = wp.vec4i(ref[left], ref[right], count[left], count[right])


def build_bvh(points: wp.array, indices: wp.array, builder: str | None = None,
              leaf_size: int | None = None) -> FlatBvh:
    """Warp's BVH over the boxes of the triangles (``indices``, three per triangle, into ``points``), built
    on the arrays' device by ``builder`` (None: Warp's default for the device) with leaves of at most
    ``leaf_size`` triangles (None: 4), laid out as a :class:`FlatBvh`."""
    return build_box_bvh(*triangle_bounds(points, indices), builder, leaf_size)


def triangle_bounds(points: wp.array, indices: wp.array) -> tuple[wp.array, wp.array]:
    """Each triangle's box (``indices``, three per triangle, into ``points``): lowers and uppers, on the arrays'
    device."""
    device = str(points.device)
    num_triangles = indices.shape[0] // 3
    lowers = wp.empty(num_triangles, dtype=wp.vec3, device=device)
    uppers = wp.empty(num_triangles, dtype=wp.vec3, device=device)
    wp.launch(triangle_boxes, num_triangles, [points, indices, lowers, uppers], device=device)
    return lowers, uppers


def build_box_bvh(lowers: wp.array, uppers: wp.array, builder: str | None = None,
                  leaf_size: int | None = None) -> FlatBvh:
    """Warp's BVH over boxes (``lowers``, ``uppers``: one per item, triangles or instances), built as
    :func:`build_bvh` builds it, laid out as a :class:`FlatBvh` whose ``leaf_triangles`` are the items."""
    device = str(lowers.device)
    num_triangles = lowers.shape[0]
    if num_triangles == 1:
        # One item: the tree is a root leaf, whatever the builder, so it is made here without one. A
        # one-triangle mesh failed tests/test_kernels_bvh.py on CUDA (H100, December 17; the run lost the
        # message), where the CPU's one-item trees read right.
        return root_leaf(lowers.numpy()[0], uppers.numpy()[0], 0, 1, np.zeros(1, np.int32))
    bvh = wp.Bvh(lowers, uppers, constructor=builder, leaf_size=leaf_size or 4)
    head = native_head(bvh, device)
    if head.num_items != num_triangles or not 0 < head.max_nodes <= max(2 * num_triangles - 1, 1):
        raise RuntimeError(LAYOUT_ERROR)
    prims, root = native_order(head, device)
    # Top-down builders and cuBQL fill the first num_nodes slots and record the depth; LBVH uses any of
    # max_nodes and records neither, so its tree is walked from the root for both.
    lbvh = head.constructor_type == LBVH
    sizes = [head.max_nodes] if lbvh else [n for n in (head.num_nodes, head.max_nodes) if 0 < n <= head.max_nodes]
    for n in dict.fromkeys(sizes):
        try:
            return _layout(*native_nodes(head, n, device), prims, root, num_triangles, -1 if lbvh else head.max_depth)
        except IndexError:
            continue
    raise RuntimeError(LAYOUT_ERROR)


def native_head(bvh: wp.Bvh, device: str) -> _NativeBvh:
    """The native ``struct BVH`` behind ``bvh`` (its id is its address, on the host or the device)."""
    return _NativeBvh.from_buffer_copy(_read(bvh.id, np.uint8, ctypes.sizeof(_NativeBvh), device).tobytes())


def native_order(head: _NativeBvh, device: str) -> tuple[np.ndarray, int]:
    """The item in each leaf slot, and the root's node index."""
    prims = _read(head.primitive_indices, np.int32, head.num_items, device)
    return prims, int(_read(head.root, np.int32, 1, device)[0])


def native_nodes(head: _NativeBvh, n: int, device: str) -> tuple[np.ndarray, np.ndarray]:
    """The first ``n`` lower and upper node halves, (n, 4) uint32 each."""
    return (_read(head.node_lowers, np.uint32, 4 * n, device).reshape(n, 4),
            _read(head.node_uppers, np.uint32, 4 * n, device).reshape(n, 4))


def _reachable(leaf: np.ndarray, a: np.ndarray, b: np.ndarray, root: int) -> tuple[np.ndarray, int]:
    """The nodes a walk from the root meets, and the inner levels on its longest path: a breadth-first walk,
    level by level (Warp's LBVH leaves nodes under its packed leaves that no walk reaches)."""
    n = len(leaf)
    seen = np.zeros(n, bool)
    frontier, depth = np.array([root]), 0
    while len(frontier):
        if np.any(seen[frontier]):
            raise RuntimeError(LAYOUT_ERROR)
        seen[frontier] = True
        inner = frontier[~leaf[frontier]]
        depth += bool(len(inner))
        frontier = np.concatenate([a[inner], b[inner]])
        if len(frontier) and (frontier.min() < 0 or frontier.max() >= n):
            raise IndexError(int(frontier.max()))  # a slot beyond those read
    return seen, depth


def _layout(lo_raw: np.ndarray, hi_raw: np.ndarray, prims: np.ndarray, root: int, num_triangles: int,
            warp_depth: int) -> FlatBvh:
    """Warp's node halves (n, 4) uint32 as a FlatBvh: its inner nodes in Warp's order, the root moved first.

    A tree whose nodes are exactly the n read (every node but the root the child of one inner node, as Warp's
    top-down builders and cuBQL leave them) is taken whole, with Warp's own depth (``warp_depth``); any other,
    or one without a recorded depth (``warp_depth`` < 0: LBVH), is walked from the root for the nodes in use
    and its depth."""
    n = len(lo_raw)
    box_lo = lo_raw[:, :3].view(np.float32)
    box_hi = hi_raw[:, :3].view(np.float32)
    leaf = (lo_raw[:, 3] >> 31) == 1
    a = (lo_raw[:, 3] & 0x7FFFFFFF).view(np.int32)  # left child, or first leaf slot
    b = (hi_raw[:, 3] & 0x7FFFFFFF).view(np.int32)  # right child, or one past the last
    if not 0 <= root < n:
        raise IndexError(root)
    inner = np.flatnonzero(~leaf)
    kids = np.concatenate([a[inner], b[inner]])
    compact = not len(kids) or kids.max() < n
    if compact:
        parents = np.bincount(kids, minlength=n)
        parents[root] += 1
        compact = bool(np.all(parents == 1))
    if compact and warp_depth >= 0:
        depth = warp_depth
    else:
        seen, depth = _reachable(leaf, a, b, root)
        inner = np.flatnonzero(seen & ~leaf)
        leaf = leaf & seen
    leaves = np.flatnonzero(leaf)
    counts = b[leaves] - a[leaves]
    if len(leaves) == 0 or counts.min() < 1 or b[leaves].max() > num_triangles:
        raise RuntimeError(LAYOUT_ERROR)
    # The leaves' slot ranges [a, b) must cover every slot once (how many ranges cover each slot: the running
    # sum of +1 at each start and -1 at each end), and the slots hold every triangle once.
    cover = np.cumsum(np.bincount(a[leaves], minlength=num_triangles + 1)
                      - np.bincount(b[leaves], minlength=num_triangles + 1))[:num_triangles]
    if np.any(cover != 1) or len(prims) != num_triangles or \
            np.any(np.bincount(prims, minlength=num_triangles) != 1):
        raise RuntimeError(LAYOUT_ERROR)
    if depth > STACK_SIZE:
        raise TreeTooDeep(f"the BVH is {depth} levels deep, more than the traversal's stack of {STACK_SIZE}")
    # references: an inner node its new index, a leaf -(first slot) - 1 (its count beside it)
    ref = np.zeros(n, np.int32)
    ref[leaves] = -a[leaves] - 1
    count = np.zeros(n, np.int32)
    count[leaves] = counts
    if not len(inner):
        return root_leaf(box_lo[root], box_hi[root], a[root], count[root], prims)
    first = np.flatnonzero(inner == root)[0]
    inner[[0, first]] = inner[[first, 0]]
    ref[inner] = np.arange(len(inner), dtype=np.int32)
    # Warp's boxes may be padded; a child's box must still lie inside its parent's (checked on a sample of
    # nodes: it tests that the floats are read where they are).
    check = inner[:: max(1, len(inner) // 4096)]
    for child in (a[check], b[check]):
        slack = 1e-5 * np.maximum(np.abs(box_lo[check]), np.abs(box_hi[check])) + 1e-30
        if np.any(box_lo[child] < box_lo[check] - slack) or np.any(box_hi[child] > box_hi[check] + slack):
            raise RuntimeError(LAYOUT_ERROR)
    # The gather in a Warp kernel, which releases the GIL: the two halves of a large mesh lay out at once.
    init_warp()
    nodes = wp.empty(len(inner), dtype=NODE, device="cpu")
    children = wp.empty(len(inner), dtype=wp.vec4i, device="cpu")
    floats = [wp.array(np.ascontiguousarray(x.view(np.float32)), dtype=wp.float32, device="cpu", copy=False)
              for x in (lo_raw, hi_raw)]
    ints = [wp.array(np.ascontiguousarray(x, np.int32), dtype=wp.int32, device="cpu", copy=False)
            for x in (inner, a, b, ref, count)]
    wp.launch(layout_inner_nodes, len(inner), floats + ints + [nodes, children], device="cpu")
    return FlatBvh(nodes.numpy(), children.numpy(), prims.astype(np.int32), depth)
