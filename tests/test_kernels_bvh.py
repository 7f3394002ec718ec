"""Deep and unbalanced BVHs must not lose hits. The traversal's stack holds 32 entries (as Warp's, which
silently stops when it overflows, ../shared/docs/warp.md); these meshes make every builder go deep, and the
closest hit of each ray through the renderer's traversal (geometry/traversal.bvh_query over warp_bvh.py's layout of each
Warp builder's tree, binary and collapsed to a BVH4) is compared with a brute-force float64 intersection over
all triangles (the oracle)."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from addon.kernels.geometry.build import build_bvh_in_halves
from addon.kernels.geometry.bvh import collapse
from addon.kernels.geometry.device_geometry import Geometry
from addon.kernels.geometry.sah import build_sah
from addon.kernels.geometry.traversal import bvh_query
from addon.kernels.geometry.upload import upload_triangle_bvh
from addon.kernels.geometry.warp_bvh import build_bvh, triangle_bounds
from addon.kernels.runtime import init_warp


@wp.kernel
def closest_hits(geo: Geometry, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
                 faces: wp.array(dtype=wp.int32), ts: wp.array(dtype=float), wide: bool):
    i = wp.tid()
    hit = bvh_query(geo.bvh, 0, origins[i], dirs[i], 1.0e30, False, wide)
    faces[i] = -1
    ts[i] = -1.0
    if hit.found:
        faces[i] = hit.face
        ts[i] = hit.t


@wp.kernel
def any_hits(geo: Geometry, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
             t_max: wp.array(dtype=float), found: wp.array(dtype=wp.int32), wide: bool):
    i = wp.tid()
    found[i] = wp.where(bvh_query(geo.bvh, 0, origins[i], dirs[i], t_max[i], True, wide).found, 1, 0)


def geometry(v: np.ndarray, t: np.ndarray, device: str, builder: str | None,
             leaf_size: int | None = None, wide: bool = False) -> Geometry:
    """The arrays of the renderer's Geometry that the traversal reads, for Warp's ``builder`` tree (collapsed
    to a BVH4 if ``wide``; builder "halves": the CPU's build of large meshes, two SAH halves joined)."""
    points = wp.array(v, dtype=wp.vec3, device=device)
    indices = wp.array(t.reshape(-1), dtype=wp.int32, device=device)
    if builder == "halves":
        tree = build_bvh_in_halves(points, t, "sah", leaf_size, wide)
    elif builder == "own_sah":  # our own (sah.py), for the CPU's mid-sized meshes, on the boxes build.py gives it
        tree = build_sah(*triangle_bounds(points, indices))
        tree = collapse(tree) if wide else tree
    else:
        tree = build_bvh(points, indices, builder, leaf_size)
        tree = collapse(tree) if wide else tree
    geo = Geometry()
    geo.bvh = upload_triangle_bvh(tree, points, device, indices)
    return geo


T_RELATIVE = 1e-4
"""How far the traversal's t (float32) may be from the brute force's (float64, on the same float32 vertices and
rays), relatively. The watertight test's t is a quotient of sums of about twenty rounded products of vertex
coordinates taken relative to the ray's origin; the rays start 3 times a target's distance from the world
origin away from it, so those coordinates are within 4 t, and t is off by at most 20 x 4 x 2⁻²⁴ ≈ 5e-6 (twice
that where a GPU fuses multiply-adds differently). 1e-4 is ten times that, and still catches a hit on the wrong
triangle wherever two triangles along a ray are more than 0.01 % of t apart."""


def brute_force(v: np.ndarray, t: np.ndarray, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Closest t per ray over all triangles (Möller-Trumbore in float64; inf for a miss)."""
    p0, p1, p2 = (v[t[:, k]].astype(np.float64) for k in range(3))
    e1, e2 = p1 - p0, p2 - p0
    best = np.full(len(origins), np.inf)
    for i in range(len(origins)):
        o, d = origins[i].astype(np.float64), dirs[i].astype(np.float64)
        pv = np.cross(d, e2)
        det = (e1 * pv).sum(1)
        ok = np.abs(det) > 0
        inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
        tv = o - p0
        u = (tv * pv).sum(1) * inv
        qv = np.cross(tv, e1)
        w = (qv @ d) * inv
        tt = (e2 * qv).sum(1) * inv
        hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (tt >= 0)
        if hit.any():
            best[i] = tt[hit].min()
    return best


def geometric_series(n: int = 56) -> tuple[np.ndarray, np.ndarray]:
    """Triangles whose size and distance grow by 1.5 at each step (1 to 5e9): every split is lopsided, and
    each builder's tree would be 56 deep. (Beyond about 1e12, Warp's ray query misses even a lone
    triangle, BVH or not: a float range limit, which camera-relative export keeps scenes far from.)"""
    s = 1.5 ** np.arange(n)
    base = np.array([[0, -0.4, -0.4], [0, 0.4, -0.4], [0, 0, 0.4]])
    v = (base[None] * s[:, None, None] + np.stack([s, np.zeros(n), np.zeros(n)], -1)[:, None, :]).reshape(-1, 3)
    return v.astype(np.float32), np.arange(3 * n, dtype=np.int32).reshape(n, 3)


def stacked(n: int = 5000) -> tuple[np.ndarray, np.ndarray]:
    """Thousands of triangles at almost the same place (nothing to split) and a few far away."""
    rng = np.random.default_rng(3)
    centres = np.vstack([rng.normal(0, 1e-4, (n, 3)), rng.uniform(-50, 50, (20, 3))])
    base = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0, 0.5, 0]])
    v = (centres[:, None, :] + base[None]).reshape(-1, 3)
    return v.astype(np.float32), np.arange(len(v), dtype=np.int32).reshape(-1, 3)


def one_triangle() -> tuple[np.ndarray, np.ndarray]:
    """A tree whose root is a leaf (its other child slots empty)."""
    return np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), np.array([[0, 1, 2]], np.int32)


def rays_at_centroids(v: np.ndarray, t: np.ndarray, count: int, seed: int):
    """Rays from random far points towards random triangles' centroids: each must hit something."""
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(t), count)
    target = v[t[pick]].astype(np.float64).mean(axis=1)
    scale = np.maximum(np.abs(target).max(axis=1, keepdims=True), 1.0)
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    origins = target - direction * 3 * scale
    return origins.astype(np.float32), direction.astype(np.float32)


def builders_for(device: str) -> list[str | None]:
    if device == "cpu":
        return [None, "sah", "median", "cubql", "halves", "own_sah"]
    return [None, "lbvh", "sah", "cubql"]


@pytest.mark.parametrize("shape", ["geometric_series", "stacked", "one_triangle"])
def test_pathological_bvh_loses_no_hits(device, shape):
    init_warp()
    v, t = {"geometric_series": geometric_series, "stacked": stacked, "one_triangle": one_triangle}[shape]()
    origins, dirs = rays_at_centroids(v, t, 400, seed=1)
    expected = brute_force(v, t, origins, dirs)
    assert np.all(np.isfinite(expected)), "the oracle itself missed a centroid"
    # Leaves of 12 triangles too: more than the renderer uses, as Warp's builders make where they stop
    # splitting at the stack's depth.
    for builder, leaf_size, wide in [(b, None, w) for b in builders_for(device) for w in (False, True)] + [
            (None, 12, False), (None, 12, True)]:
        geo = geometry(v, t, device, builder, leaf_size, wide)
        layout = "BVH4" if wide else "BVH2"
        faces = wp.empty(len(origins), dtype=wp.int32, device=device)
        ts = wp.empty(len(origins), dtype=float, device=device)
        wp.launch(closest_hits, len(origins), inputs=[geo, wp.array(origins, dtype=wp.vec3, device=device),
                                                      wp.array(dirs, dtype=wp.vec3, device=device), faces, ts,
                                                      wide], device=device)
        got_t = ts.numpy().astype(np.float64)
        lost = np.flatnonzero(faces.numpy() < 0)
        what = f"{shape}, builder {builder or 'default'}, {layout}"
        assert len(lost) == 0, f"{what}: {len(lost)} of {len(origins)} hits lost"
        # float32 against float64: a relative difference of a few ulps of the distance.
        rel = np.abs(got_t - expected) / np.maximum(expected, 1e-30)
        assert np.all(rel < T_RELATIVE), f"{what}: closest hit wrong, max rel {rel.max()}"
        # Shadow rays (any hit): something lies before a limit just past the closest hit, nothing before one
        # just short of it.
        for factor, want in ((1.001, 1), (0.999, 0)):
            found = wp.empty(len(origins), dtype=wp.int32, device=device)
            wp.launch(any_hits, len(origins), inputs=[geo, wp.array(origins, dtype=wp.vec3, device=device),
                                                      wp.array(dirs, dtype=wp.vec3, device=device),
                                                      wp.array((expected * factor).astype(np.float32), device=device),
                                                      found, wide], device=device)
            wrong = int(np.sum(found.numpy() != want))
            assert wrong == 0, f"{what}: {wrong} shadow rays wrong at {factor} t"
        print(f"\nMEASURED {shape} ({len(t)} triangles), builder {builder or 'default'}, {layout}, leaves of "
              f"{leaf_size or 4} on {device}: 0 of {len(origins)} hits lost, largest relative t error "
              f"{rel.max():.1e}; shadow rays right")


def test_rays_through_shared_edges_and_vertices_hit(device):
    """Watertightness: rays aimed exactly at the shared vertices and edge midpoints of a triangulated grid (every
    point inside it) all hit, from several tilted directions (Woop et al. 2013 decide an edge the same way for
    both triangles that share it, and recompute a zero edge function in double precision)."""
    init_warp()
    n = 12
    gx, gy = np.meshgrid(np.arange(n + 1, dtype=np.float32), np.arange(n + 1, dtype=np.float32))
    v = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size, np.float32)], 1) * 0.25
    k = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    t = np.concatenate([np.stack([k, k + 1, k + n + 2], 1), np.stack([k, k + n + 2, k + n + 1], 1)]).astype(np.int32)
    # targets: interior vertices and the midpoints of interior edges (exact in binary)
    inner = np.arange(1, n) * 0.25
    tx, ty = np.meshgrid(np.concatenate([inner, inner + 0.125]), np.concatenate([inner, inner + 0.125]))
    targets = np.stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)], 1)
    rng = np.random.default_rng(5)
    dirs = rng.normal(size=(len(targets), 3)) * [0.3, 0.3, 1.0]
    dirs[:, 2] = -np.abs(dirs[:, 2])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = targets - 3.0 * dirs
    for wide in (False, True):
        geo = geometry(v, t, device, None, wide=wide)
        faces = wp.empty(len(origins), dtype=wp.int32, device=device)
        ts = wp.empty(len(origins), dtype=float, device=device)
        wp.launch(closest_hits, len(origins),
                  inputs=[geo, wp.array(origins.astype(np.float32), dtype=wp.vec3, device=device),
                          wp.array(dirs.astype(np.float32), dtype=wp.vec3, device=device), faces, ts, wide],
                  device=device)
        missed = int(np.sum(faces.numpy() < 0))
        assert missed == 0, f"{missed} of {len(origins)} rays through shared edges or vertices went through the grid"
    print(f"\nMEASURED watertight grid on {device}: 0 of {len(origins)} rays through edges and vertices missed "
          "(BVH2 and BVH4)")


def native_sah_tree(v: np.ndarray, t: np.ndarray):
    """Warp's SAH tree (leaves of 2) of a mesh, built on the CPU and read as warp_bvh.py reads it, before its
    layout: (native head, lower and upper node halves, leaf-slot triangles, root)."""
    from addon.kernels.geometry import warp_bvh as bvh_module

    init_warp()
    points = wp.array(v, dtype=wp.vec3, device="cpu")
    indices = wp.array(t.reshape(-1), dtype=wp.int32, device="cpu")
    native = wp.Bvh(*bvh_module.triangle_bounds(points, indices), constructor="sah", leaf_size=2)
    head = bvh_module.native_head(native, "cpu")
    lo, hi = bvh_module.native_nodes(head, head.num_nodes, "cpu")
    return (head, lo, hi) + bvh_module.native_order(head, "cpu")


def test_tree_with_unreachable_nodes_and_a_big_leaf(device):
    """A tree laid out as Warp's LBVH leaves it (a subtree muted under a packed leaf, its nodes unreachable),
    made here from a SAH tree by turning the root's larger child into one leaf of its whole subtree: warp_bvh.py walks
    it from the root for the nodes in use, and the traversal finds every hit through the big leaf."""
    from addon.kernels.geometry import warp_bvh as bvh_module

    v, t = stacked(300)
    origins, dirs = rays_at_centroids(v, t, 200, seed=2)
    expected = brute_force(v, t, origins, dirs)
    # The tree is built and edited on the CPU (whatever Warp's default device), then uploaded to ``device``.
    head, lo, hi, prims, root = native_sah_tree(v, t)
    n = head.num_nodes
    def leaf_slots(node: int) -> tuple[int, int]:
        """The slots a subtree's leaves cover (contiguous in a top-down tree)."""
        stack, first, last = [node], len(t), 0
        while stack:
            k = stack.pop()
            if lo[k, 3] >> 31:
                first, last = min(first, int(lo[k, 3] & 0x7FFFFFFF)), max(last, int(hi[k, 3] & 0x7FFFFFFF))
            else:
                stack += [int(lo[k, 3] & 0x7FFFFFFF), int(hi[k, 3] & 0x7FFFFFFF)]
        return first, last

    # the root's larger child
    child = max((int(lo[root, 3] & 0x7FFFFFFF), int(hi[root, 3] & 0x7FFFFFFF)),
                key=lambda c: leaf_slots(c)[1] - leaf_slots(c)[0])
    first, last = leaf_slots(child)
    assert last - first > 8, "the muted subtree should hold a big leaf"
    lo[child, 3] = (1 << 31) | first
    hi[child, 3] = (hi[child, 3] & 0x80000000) | last
    tree = bvh_module._layout(lo, hi, prims, root, len(t), head.max_depth)
    assert len(tree.nodes) < n // 2, "the muted nodes are dropped"
    pts, idx = wp.array(v, dtype=wp.vec3, device=device), wp.array(t.reshape(-1), dtype=wp.int32, device=device)
    for wide in (False, True):
        geo = Geometry()
        geo.bvh = upload_triangle_bvh(collapse(tree) if wide else tree, pts, device, idx)
        faces = wp.empty(len(origins), dtype=wp.int32, device=device)
        ts = wp.empty(len(origins), dtype=float, device=device)
        wp.launch(closest_hits, len(origins), inputs=[geo, wp.array(origins, dtype=wp.vec3, device=device),
                                                      wp.array(dirs, dtype=wp.vec3, device=device), faces, ts,
                                                      wide], device=device)
        rel = np.abs(ts.numpy().astype(np.float64) - expected) / expected
        assert np.all(faces.numpy() >= 0) and np.all(rel < T_RELATIVE), f"wide {wide}: max rel {rel.max()}"
    print(f"\nMEASURED LBVH-like tree ({n} nodes, a leaf of {last - first} triangles) on {device}: "
          f"{len(tree.nodes)} inner nodes kept, 0 of {len(origins)} hits lost")


def test_a_tree_read_wrong_fails_loudly():
    """warp_bvh._layout checks what it reads: leaf ranges that overlap or leave a slot out, or slots that hold a
    triangle twice, raise (a Warp whose layout differs must fail, not lose hits); the tree as Warp left it lays
    out."""
    from addon.kernels.geometry import warp_bvh as bvh_module

    v, t = stacked(300)
    head, lo, hi, prims, root = native_sah_tree(v, t)
    assert len(bvh_module._layout(lo, hi, prims, root, len(t), head.max_depth).leaf_triangles) == len(t)
    leaves = np.flatnonzero(lo[:, 3] >> 31)
    # a leaf of two or more slots made one shorter: the next leaf's first slot is then covered by none
    two = leaves[(hi[leaves, 3] & 0x7FFFFFFF) - (lo[leaves, 3] & 0x7FFFFFFF) >= 2][0]
    short = hi.copy()
    short[two, 3] -= 1
    overlap = lo.copy()  # a leaf's range starts one slot early: that slot is covered twice
    start = leaves[(lo[leaves, 3] & 0x7FFFFFFF) > 0][0]
    overlap[start, 3] -= 1
    twice = prims.copy()
    twice[1] = twice[0]
    for name, (lower, upper, slots) in {"a slot left out": (lo, short, prims),
                                        "a slot covered twice": (overlap, hi, prims),
                                        "a triangle in two slots": (lo, hi, twice)}.items():
        with pytest.raises(RuntimeError, match="layout"):
            bvh_module._layout(lower, upper, slots, root, len(t), head.max_depth)
            pytest.fail(f"{name}: laid out without complaint")



def binned_sah_costs(lo: np.ndarray, hi: np.ndarray, bins: int) -> np.ndarray:
    """(3, bins - 1) the SAH cost (half-areas of the two sides' boxes times their counts, float64; inf where a
    side is empty) of each plane between centroid bins along each axis, written out plainly for one node."""
    c = 0.5 * (lo.astype(np.float64) + hi)
    c_lo, span = c.min(axis=0), np.ptp(c, axis=0)
    costs = np.full((3, bins - 1), np.inf)
    for axis in range(3):
        if span[axis] <= 0:
            continue
        b = np.minimum(((c[:, axis] - c_lo[axis]) * bins / span[axis]).astype(int), bins - 1)
        for p in range(bins - 1):
            left = b <= p
            if left.any() and not left.all():
                costs[axis, p] = sum(box_half_area(lo[side], hi[side]) * side.sum() for side in (left, ~left))
    return costs


def box_half_area(lo: np.ndarray, hi: np.ndarray) -> float:
    d = hi.max(axis=0).astype(np.float64) - lo.min(axis=0)
    return d[0] * d[1] + d[1] * d[2] + d[2] * d[0]


@pytest.mark.parametrize("case", ["random", "grid", "one_point"])
def test_own_sah_tree_is_tight_complete_and_splits_the_root_at_its_best_plane(case):
    """Our binned-SAH builder (sah.py): every triangle in exactly one leaf, each box a parent stores the exact
    union of its subtree's triangle boxes, children numbered after their parent (level by level), no leaf above
    LEAF_MAX triangles short of the stack's depth, and the root split at the plane of lowest binned SAH cost,
    found here by trying all 3 x 15 planes (float64; the builder sums costs in float64 from float32 areas, so
    the two agree to 1e-6). Where all centroids coincide no plane splits, and the root is halved."""
    from addon.kernels.geometry.bvh import STACK_SIZE
    from addon.kernels.geometry.sah import BINS, LEAF_MAX

    init_warp()
    rng = np.random.default_rng(3)
    if case == "random":
        c = rng.random((3000, 3)) * [10, 4, 1]
        size = rng.random((3000, 3)) * 0.2
        lo, hi = (c - size).astype(np.float32), (c + size).astype(np.float32)
    elif case == "grid":
        g = np.stack(np.meshgrid(np.arange(30), np.arange(20), [0], indexing="ij"), -1).reshape(-1, 3)
        lo, hi = g.astype(np.float32), (g + [1, 1, 0]).astype(np.float32)
    else:
        lo, hi = np.full((40, 3), -1, np.float32), np.ones((40, 3), np.float32)
    tree = build_sah(lo, hi)
    n = len(lo)
    assert np.array_equal(np.sort(tree.leaf_triangles), np.arange(n))
    covered = np.zeros(n, int)

    def check(node: int, depth: int) -> np.ndarray:
        """The triangles under inner node ``node``, its children checked on the way."""
        found = []
        for s in range(2):
            child, count = tree.children[node, s], tree.children[node, 2 + s]
            if child < 0:
                first = -child - 1
                assert count <= LEAF_MAX or depth + 1 >= STACK_SIZE - 1, (node, count)
                covered[first:first + count] += 1
                under = tree.leaf_triangles[first:first + count]
            else:
                assert child > node and count == 0
                under = check(child, depth + 1)
            assert np.array_equal(tree.nodes[node, :, 2 * s], lo[under].min(axis=0))
            assert np.array_equal(tree.nodes[node, :, 2 * s + 1], hi[under].max(axis=0))
            found.append(under)
        return np.concatenate(found)

    check(0, 0)
    assert np.all(covered == 1), "a leaf slot covered twice or not at all"
    child, count = tree.children[0, 0], tree.children[0, 2]
    left = np.zeros(n, bool)
    left[tree.leaf_triangles[-child - 1:-child - 1 + count] if child < 0 else check(child, 1)] = True
    costs = binned_sah_costs(lo, hi, BINS)
    if np.isinf(costs).all():
        assert left.sum() == n // 2, left.sum()
    else:
        cost = sum(box_half_area(lo[side], hi[side]) * side.sum() for side in (left, ~left))
        assert cost <= costs.min() * (1 + 1e-6), (cost, costs.min())
    print(f"\nMEASURED own SAH tree, {case}: {n} triangles, {len(tree.nodes)} inner nodes, depth {tree.depth}; "
          f"root split {left.sum()} | {n - left.sum()}")
