"""The BVH layouts our traversal reads (traversal.py), and the operations on them.

A binary tree, :class:`FlatBvh`, holds both child boxes in the parent (one 48-byte read per visited inner
node: Aila and Laine, "Understanding the Efficiency of Ray Traversal on GPUs", HPG 2009), and its leaves are
ranges of leaf slots whose triangles' vertices are copied in leaf order (:func:`leaf_points`), so that a leaf
is read without lookups. A wide tree, :class:`WideBvh`, is a binary one collapsed to four children a node
(:func:`collapse`), whose four boxes are tested at once. Trees of several meshes are concatenated (instances)
or joined under a new root (a mesh built in halves). Where the trees come from: warp_bvh.py (Warp's builders)
and sah.py (our own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..portable import portable_kernel
from ..runtime import init_warp, launch_in_slices

NODE = wp.types.matrix(shape=(3, 4), dtype=wp.float32)
"""An inner node's two child boxes: rows x, y, z of (lower 0, upper 0, lower 1, upper 1)."""
STACK_SIZE = 32
"""Entries of the traversal's stack (traversal.py); a tree deeper than this is refused."""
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


def root_leaf(lower: np.ndarray, upper: np.ndarray, first: int, count: int, leaf_triangles: np.ndarray) -> FlatBvh:
    """A tree whose root is one leaf (``count`` slots from ``first``, in the box lower-upper): one node whose
    second child is empty."""
    nodes = np.zeros((1, 3, 4), np.float32)
    nodes[0, :, 0], nodes[0, :, 1] = lower, upper
    nodes[0, :, 2:] = EMPTY_BOX
    children = np.array([[-int(first) - 1, -1, int(count), 0]], np.int32)
    return FlatBvh(nodes, children, leaf_triangles.astype(np.int32), 0)


@portable_kernel
def gather_leaf_points(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                       leaf_triangles: wp.array(dtype=wp.int32), first: int, out: wp.array(dtype=wp.vec3)):
    k = first + wp.tid()
    tri = leaf_triangles[k // 3]
    out[k] = points[indices[3 * tri + k % 3]]


def leaf_points(points: wp.array, indices: wp.array, leaf_triangles: wp.array) -> wp.array:
    """The three vertices of each leaf slot's triangle, in leaf order (on the arrays' device)."""
    device = points.device
    out = wp.empty(3 * leaf_triangles.shape[0], dtype=wp.vec3, device=device)
    launch_in_slices(lambda first, count: wp.launch(gather_leaf_points, count,
                                                    [points, indices, leaf_triangles, first, out], device=device),
                     out.shape[0], device)
    return out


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


@portable_kernel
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
    Benthin and Boulos, "Getting Rid of Packets", 2008), one CPU thread per wide node in ``collapse_kernel``.
    It halves the levels a ray goes down, and the four boxes of a node are tested at once (on the CPU the faster
    layout, on CUDA the slower: docs/decisions.md)."""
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
