"""A triangle mesh's BVH in the layout our traversal reads (traversal.py): Warp builds the tree, we lay it out.

Warp's builders are fast native code (SAH on the CPU; LBVH or cuBQL on a GPU), but its traversal
(``mesh_query_ray``) reads each child's box from two arrays, looks each triangle up through two index arrays,
and recomputes the watertight test's per-ray constants for every triangle. So the tree Warp builds is read
back from Warp's native ``struct BVH`` (``warp/native/bvh.h`` of the pinned Warp 1.19: nodes are two 16-byte
halves, lower and upper, each three floats and a 31-bit index with a leaf bit) and laid out as a BVH2 with
both child boxes in the parent, one 48-byte read per visited inner node (Aila and Laine, "Understanding the
Efficiency of Ray Traversal on GPUs", HPG 2009), the triangles' vertices copied in leaf order.

The read is checked, so that a Warp whose layout differs fails loudly instead of losing hits: every triangle
sits in exactly one leaf, every child box lies inside its parent's, and the tree fits the traversal's stack.
"""

from __future__ import annotations

import ctypes
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import warp as wp

from .device import cpu_threads, init_warp

NODE = wp.types.matrix(shape=(3, 4), dtype=wp.float32)
"""An inner node's two child boxes: rows x, y, z of (lower 0, upper 0, lower 1, upper 1)."""
STACK_SIZE = 32
"""Entries of the traversal's stack (traversal.py); a tree deeper than this is refused."""
LAYOUT_ERROR = "Warp's BVH is not in the layout warptrace reads (warp-lang 1.19.0 is the one it pins)"
EMPTY_BOX = 3.0e38
"""An empty child slot (the missing second child of a root that is a leaf; a wide node's unused slots) gets the
box of the one point (EMPTY_BOX, EMPTY_BOX, EMPTY_BOX), which no ray meets: its slabs give entry = exit =
(EMPTY_BOX - o) / d on every axis, beyond any t_max where d > 0 and behind the origin where d < 0. (The
inverted box [EMPTY_BOX, -EMPTY_BOX] would not do: its slabs are all of space, so every ray enters it.)"""


class TreeTooDeep(RuntimeError):
    """A builder's tree is deeper than the traversal's stack (Warp's SAH and median builders never are: they
    stop splitting at depth 31)."""


@dataclass
class FlatBvh:
    """A BVH2 over a mesh's triangles; node 0 is the root. ``children[n]`` are inner node n's two children
    and their triangle counts: a child >= 0 is an inner node (count 0), a child < 0 a leaf ``-start - 1`` of
    that many triangles from leaf slot ``start``."""

    nodes: np.ndarray
    """(n, 3, 4) float32, in the layout of :data:`NODE`."""
    children: np.ndarray
    """(n, 4) int32: child 0, child 1, count 0, count 1."""
    leaf_triangles: np.ndarray
    """(m,) int32: the mesh triangle in each leaf slot (in a top-level tree, the instance)."""
    depth: int
    """Inner nodes on the longest path from the root."""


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


@wp.kernel(enable_backward=False)
def triangle_boxes(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                   lowers: wp.array(dtype=wp.vec3), uppers: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    a = points[indices[3 * i]]
    b = points[indices[3 * i + 1]]
    c = points[indices[3 * i + 2]]
    lowers[i] = wp.min(wp.min(a, b), c)
    uppers[i] = wp.max(wp.max(a, b), c)


@wp.kernel(enable_backward=False)
def gather_leaf_points(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                       leaf_triangles: wp.array(dtype=wp.int32), first: int, out: wp.array(dtype=wp.vec3)):
    k = first + wp.tid()
    tri = leaf_triangles[k // 3]
    out[k] = points[indices[3 * tri + k % 3]]


PARALLEL_GATHER = 300_000
"""From this many leaf vertices on, the CPU gathers them in one slice per core (Warp runs a CPU launch on one
thread and releases the GIL): on two cores, million's 4.9 M leaf vertices gathered in random leaf order take
0.09 s instead of 0.19 (median of 10)."""


def leaf_points(points: wp.array, indices: wp.array, leaf_triangles: wp.array) -> wp.array:
    """The three vertices of each leaf slot's triangle, in leaf order (on the arrays' device)."""
    device = points.device
    out = wp.empty(3 * leaf_triangles.shape[0], dtype=wp.vec3, device=device)
    n = out.shape[0]
    threads = cpu_threads() if device.is_cpu and n >= PARALLEL_GATHER else 1
    bounds = [n * i // threads for i in range(threads + 1)]

    def gather(i: int) -> None:
        wp.launch(gather_leaf_points, bounds[i + 1] - bounds[i], [points, indices, leaf_triangles, bounds[i], out],
                  device=device)

    if threads == 1:
        gather(0)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(gather, range(threads)))
    return out


def build_bvh(points: wp.array, indices: wp.array, builder: str | None = None,
              leaf_size: int | None = None) -> FlatBvh:
    """Warp's BVH over the boxes of the triangles (``indices``, three per triangle, into ``points``), built
    on the arrays' device by ``builder`` (None: Warp's default for the device) with leaves of at most
    ``leaf_size`` triangles (None: 4), laid out as a :class:`FlatBvh`."""
    device = str(points.device)
    num_triangles = indices.shape[0] // 3
    lowers = wp.empty(num_triangles, dtype=wp.vec3, device=device)
    uppers = wp.empty(num_triangles, dtype=wp.vec3, device=device)
    wp.launch(triangle_boxes, num_triangles, [points, indices, lowers, uppers], device=device)
    return build_box_bvh(lowers, uppers, builder, leaf_size)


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


def root_leaf(lower: np.ndarray, upper: np.ndarray, first: int, count: int, leaf_triangles: np.ndarray) -> FlatBvh:
    """A tree whose root is one leaf (``count`` slots from ``first``, in the box lower-upper): one node whose
    second child is empty."""
    nodes = np.zeros((1, 3, 4), np.float32)
    nodes[0, :, 0], nodes[0, :, 1] = lower, upper
    nodes[0, :, 2:] = EMPTY_BOX
    children = np.array([[-int(first) - 1, -1, int(count), 0]], np.int32)
    return FlatBvh(nodes, children, leaf_triangles.astype(np.int32), 0)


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
    slots = np.repeat(a[leaves], counts) + (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts))
    if len(slots) != num_triangles or np.any(np.bincount(prims[slots], minlength=num_triangles) != 1):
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
    left, right = a[inner], b[inner]
    # Warp's boxes may be padded; a child's box must still lie inside its parent's (checked on a sample of
    # nodes: it tests that the floats are read where they are).
    check = inner[:: max(1, len(inner) // 4096)]
    for child in (a[check], b[check]):
        slack = 1e-5 * np.maximum(np.abs(box_lo[check]), np.abs(box_hi[check])) + 1e-30
        if np.any(box_lo[child] < box_lo[check] - slack) or np.any(box_hi[child] > box_hi[check] + slack):
            raise RuntimeError(LAYOUT_ERROR)
    nodes = np.empty((len(inner), 3, 4), np.float32)
    nodes[:, :, 0] = box_lo[left]
    nodes[:, :, 1] = box_hi[left]
    nodes[:, :, 2] = box_lo[right]
    nodes[:, :, 3] = box_hi[right]
    children = np.stack([ref[left], ref[right], count[left], count[right]], 1)
    return FlatBvh(nodes, children, prims.astype(np.int32), depth)


def concatenate(trees: list) -> tuple:
    """Several meshes' trees (all :class:`FlatBvh` or all :class:`WideBvh`) as one (node and leaf-slot references
    moved by the trees before each), and each tree's root node in it; leaf triangles keep their own mesh's
    numbering."""
    node_start = np.cumsum([0] + [len(t.nodes) for t in trees])
    slot_start = np.cumsum([0] + [len(t.leaf_triangles) for t in trees])
    children = []
    for tree, n0, s0 in zip(trees, node_start, slot_start):
        c = tree.children.astype(np.int64)
        width = c.shape[1] // 2
        # an inner node moves by n0, a leaf -(first slot) - 1 by s0 slots; counts stay
        c[:, :width] = np.where(c[:, :width] >= 0, c[:, :width] + n0, c[:, :width] - s0)
        children.append(c)
    if max(node_start[-1], slot_start[-1]) >= 2**31:
        raise RuntimeError("too many instanced triangles for the BVH's 32-bit references")
    flat = type(trees[0])(np.concatenate([t.nodes for t in trees]), np.concatenate(children).astype(np.int32),
                          np.concatenate([t.leaf_triangles for t in trees]), max(t.depth for t in trees))
    return flat, node_start[:-1].astype(np.int32)


WIDE_BVH = {"cpu": True, "cuda": False}
"""Whether meshes are traced through a wide tree (:class:`WideBvh`) rather than the binary one, per kind of
device. On the CPU the wide tree traces 1.15-1.35 x as many rays per second, same hits (benchmarks/
bvh2_experiment.py, this 2-core VM). On CUDA the binary tree is faster on every bench scene (H100, 1024², 256
spp, ``render_npz.py --bvh binary wide``, M samples/s: cornell 243 / 178, sun_room 103 / 65, many_lights 292 /
238, million 288 / 261): the wide traversal's sorted stack lives in local memory there."""


def uses_wide_bvh(device) -> bool:
    return WIDE_BVH["cuda" if str(device).startswith("cuda") else "cpu"]


NODE4 = wp.types.matrix(shape=(6, 4), dtype=wp.float32)
"""A wide node's four child boxes: rows lower x, y, z and upper x, y, z, a column per child, so that the slab
test of all four is six vec4 operations."""
CHILDREN4 = wp.types.vector(length=8, dtype=wp.int32)
"""A wide node's four child references (as in :class:`FlatBvh`: >= 0 a wide node, < 0 a leaf) and their counts."""
WIDE_STACK_SIZE = 3 * (STACK_SIZE // 2) + 1
"""Entries of the wide traversal's stack. A binary tree within STACK_SIZE levels collapses to at most half as
many wide levels, and each level leaves at most three children on the stack; the traversal writes one entry
past the top before deciding to keep it."""


@dataclass
class WideBvh:
    """A BVH4 over a mesh's triangles (:func:`collapse` of a :class:`FlatBvh`); node 0 is the root."""

    nodes: np.ndarray
    """(n, 6, 4) float32, in the layout of :data:`NODE4`; an unused slot has the box of :data:`EMPTY_BOX`."""
    children: np.ndarray
    """(n, 8) int32: four references, then their counts (an unused slot: leaf -1, count 0)."""
    leaf_triangles: np.ndarray
    """(m,) int32, as in the binary tree it came from (the leaves are the same)."""
    depth: int
    """Wide nodes on the longest path from the root."""


@wp.kernel(enable_backward=False)
def collapse_kernel(nodes: wp.array(dtype=NODE), kids: wp.array(dtype=wp.vec4i), wide: wp.array(dtype=wp.int32),
                    index: wp.array(dtype=wp.int32), out_nodes: wp.array(dtype=NODE4),
                    out_children: wp.array(dtype=CHILDREN4)):
    """Wide node w from binary node wide[w]: a leaf child keeps slot 2j, an inner child gives its two children
    slots 2j and 2j + 1 (``index``: a binary node's wide number)."""
    w = wp.tid()
    b = wide[w]
    node = NODE4()
    refs = CHILDREN4()
    for slot in range(4):
        for row in range(6):
            node[row, slot] = EMPTY_BOX
        refs[slot] = -1
        refs[4 + slot] = 0
    k = kids[b]
    for j in range(2):
        child = k[j]
        for g in range(2):
            source, pair, ref, count, used = b, j, child, k[2 + j], g == 0
            if child >= 0:
                grand = kids[child]
                source, pair, ref, count, used = child, g, grand[g], grand[2 + g], True
                if ref >= 0:
                    ref = index[ref]
            if used:
                box = nodes[source]
                slot = 2 * j + g
                for axis in range(3):
                    node[axis, slot] = box[axis, 2 * pair]
                    node[3 + axis, slot] = box[axis, 2 * pair + 1]
                refs[slot] = ref
                refs[4 + slot] = count
    out_nodes[w] = node
    out_children[w] = refs


def collapse(tree: FlatBvh) -> WideBvh:
    """``tree`` as a BVH4 with the same leaves: each inner node at an even level becomes a wide node whose children
    are its inner children's children and its leaf children (the plain collapse of a binary tree, as in Wald,
    Benthin and Boulos, "Getting Rid of Packets", 2008), one CPU thread per wide node in ``collapse_kernel``
    (the same tree as numpy's gathers gave, 5-7 x faster: 0.02 s for 250k wide nodes). It halves the levels a
    ray goes down, and the four boxes of a node are tested at once; on the CPU it traces 1.15-1.35 x as many
    rays per second (benchmarks/bvh2_experiment.py)."""
    kids = tree.children
    n = len(kids)
    level = np.zeros(n, np.int64)
    frontier, d = np.array([0]), 0
    while len(frontier):
        level[frontier] = d
        frontier = kids[frontier, :2].ravel()
        frontier = frontier[frontier >= 0]
        d += 1
    wide = np.flatnonzero(level % 2 == 0)  # node 0 first: it is the root
    if (d + 1) // 2 > STACK_SIZE // 2:
        raise TreeTooDeep(f"the BVH is {d} levels deep, more than the wide traversal's stack allows")
    index = np.full(n, -1, np.int32)
    index[wide] = np.arange(len(wide), dtype=np.int32)
    init_warp()
    nodes = wp.empty(len(wide), dtype=NODE4, device="cpu")
    children = wp.empty(len(wide), dtype=CHILDREN4, device="cpu")
    wp.launch(collapse_kernel, len(wide), [wp.array(tree.nodes, dtype=NODE, device="cpu", copy=False),
                                           wp.array(kids, dtype=wp.vec4i, device="cpu", copy=False),
                                           wp.array(wide.astype(np.int32), dtype=wp.int32, device="cpu"),
                                           wp.array(index, dtype=wp.int32, device="cpu", copy=False),
                                           nodes, children], device="cpu")
    nodes, children = nodes.numpy(), children.numpy()
    return WideBvh(nodes, children, tree.leaf_triangles, (d + 1) // 2)


def root_box(tree: FlatBvh | WideBvh) -> tuple[np.ndarray, np.ndarray]:
    """The box around a tree: the union of its root's used child boxes."""
    root, kids = tree.nodes[0], tree.children[0]
    width = len(kids) // 2
    used = (kids[:width] >= 0) | (kids[width:] > 0)
    if isinstance(tree, WideBvh):
        return root[:3, used].min(axis=1), root[3:, used].max(axis=1)
    lo, hi = root[:, 0::2][:, used], root[:, 1::2][:, used]
    return lo.min(axis=1), hi.max(axis=1)


def join(first: FlatBvh | WideBvh, second: FlatBvh | WideBvh) -> FlatBvh | WideBvh:
    """Two trees of the same kind as one, under a new root whose two children are their roots; the second
    tree's leaf slots follow the first's. Each array is written once, into its place (million's two halves:
    23 MB of nodes), rather than concatenated and then shifted."""
    wide = isinstance(first, WideBvh)
    n0, n1 = len(first.nodes), len(second.nodes)
    s0 = len(first.leaf_triangles)
    if 1 + n0 + n1 >= 2**31 or s0 + len(second.leaf_triangles) >= 2**31:
        raise RuntimeError("too many triangles for the BVH's 32-bit references")
    depth = max(first.depth, second.depth) + 1
    if depth > (STACK_SIZE // 2 if wide else STACK_SIZE):
        raise TreeTooDeep(f"the joined BVH is {depth} levels deep, more than the traversal's stack allows")
    nodes = np.empty((1 + n0 + n1,) + first.nodes.shape[1:], np.float32)
    children = np.empty((1 + n0 + n1, first.children.shape[1]), np.int32)
    width = children.shape[1] // 2
    nodes[1:1 + n0], nodes[1 + n0:] = first.nodes, second.nodes
    children[1:1 + n0], children[1 + n0:] = first.children, second.children
    # Every inner node moves down one for the new root, the second tree's by the first's nodes as well; the
    # second tree's leaves (-(first slot) - 1) move by the first's slots. Counts stay.
    for refs, shift in ((children[1:1 + n0, :width], (1, 0)), (children[1 + n0:, :width], (1 + n0, -s0))):
        refs += np.where(refs >= 0, np.int32(shift[0]), np.int32(shift[1]))
    (lo0, hi0), (lo1, hi1) = root_box(first), root_box(second)
    if wide:
        nodes[0] = EMPTY_BOX
        nodes[0, :3, 0], nodes[0, 3:, 0], nodes[0, :3, 1], nodes[0, 3:, 1] = lo0, hi0, lo1, hi1
        children[0] = [1, 1 + n0, -1, -1, 0, 0, 0, 0]
    else:
        nodes[0] = np.stack([lo0, hi0, lo1, hi1], axis=1)
        children[0] = [1, 1 + n0, 0, 0]
    return type(first)(nodes, children, np.concatenate([first.leaf_triangles, second.leaf_triangles]), depth)


def build_bvh_in_halves(points: wp.array, triangles: np.ndarray, builder: str | None, leaf_size: int | None,
                        wide: bool) -> FlatBvh | WideBvh:
    """A CPU mesh's BVH built as two halves at once, on two threads (Warp's builders release the GIL), then
    joined under one root: the triangles split at the median of their centroids along the mesh's longest
    axis, each half built by ``builder`` and laid out (and, if ``wide``, collapsed) on its own thread. Warp's
    builders are single-threaded, so the builds take half as long on two cores (cuBQL on two sets of 800k
    boxes: 0.84 s one after the other, 0.49 s at once); with the layout, collapse and the split itself, the
    1.6 M-triangle mesh of million takes 0.36-0.47 s instead of 0.44-0.60. Fewer than two triangles are built
    whole."""
    if len(triangles) < 2:
        tree = build_bvh(points, wp.array(triangles.reshape(-1), dtype=wp.int32, device=points.device), builder,
                         leaf_size)
        return collapse(tree) if wide else tree
    v = points.numpy()
    lo, hi = v.min(axis=0), v.max(axis=0)
    axis = int(np.argmax(hi - lo))
    x = v[:, axis]
    centre = x[triangles[:, 0]] + x[triangles[:, 1]] + x[triangles[:, 2]]
    below = centre < np.partition(centre, len(centre) // 2)[len(centre) // 2]
    if not 0 < np.count_nonzero(below) < len(below):  # all centroids alike: halves by index
        below = np.arange(len(below)) < len(below) // 2
    halves = [np.flatnonzero(below), np.flatnonzero(~below)]

    def build(ids: np.ndarray):
        part = wp.array(np.ascontiguousarray(triangles[ids]).reshape(-1), dtype=wp.int32, device=points.device)
        tree = build_bvh(points, part, builder, leaf_size)
        tree.leaf_triangles = ids[tree.leaf_triangles].astype(np.int32)  # the mesh's numbering
        return collapse(tree) if wide else tree

    with ThreadPoolExecutor(2) as pool:
        return join(*pool.map(build, halves))
