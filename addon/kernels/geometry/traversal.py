"""Ray queries over the whole scene, through BVH traversals of our own over bvh.py's layouts: the flattened
world-space mesh and, where the scene has them, instances (a top-level BVH over instance bounds, then each
unique mesh's tree, rays moved into object space). Each tree is binary, or collapsed to a BVH4
(options.BvhOptions.wide per kind of device, Features.wide_bvh in the kernel): with wide trees the top level
is ours too, walked by the same wide walk as the meshes' trees (nearest instance first); with binary ones it
is Warp's ``bvh_query_ray``.

The object-space ray keeps the world direction's scale (it is not renormalized), so ``t`` is the same world
distance in every instance and the closest hit over all of them is a plain minimum. Each mesh query is bounded
by the best t so far. The binary stack holds 32 entries, as Warp's does (the wide one what a collapsed tree of
that depth needs); bvh.py refuses a deeper tree and build.py builds that mesh's with SAH instead, which stops
splitting in time (../shared/docs/warp.md).

(No ``from __future__ import annotations`` here: :func:`wide_walk` annotates its Warp function with the leaf
context it is given, which Warp reads from the annotations at definition time.)
"""

import warp as wp

from .bvh import CHILDREN4, NODE4, STACK_SIZE, WIDE_STACK_SIZE
from .device_geometry import Geometry, InstanceSet, SurfaceHit, TriangleBvh, normal_matrix
from .points import points_query
from .triangle import ShearedRay, box_ray, intersect_triangle, shear_ray

MISS = wp.constant(1.0e38)
"""box_entry's answer for a box the ray misses within its interval."""


@wp.func
def box_entry(lo: wp.vec3, hi: wp.vec3, r: ShearedRay, t_max: float) -> float:
    """Where the ray enters the box within [0, t_max], or MISS. The exit distance grows by 1 + 2 gamma(3) so
    that rounding never culls a box the ray touches (pbrt-v4, 6.1.2)."""
    t0 = wp.cw_mul(lo - r.o, r.inv_d)
    t1 = wp.cw_mul(hi - r.o, r.inv_d)
    near = wp.min(t0, t1)
    far = wp.max(t0, t1)
    enter = wp.max(wp.max(near[0], near[1]), wp.max(near[2], 0.0))
    leave = wp.min(wp.min(far[0], far[1]), wp.min(far[2], t_max))
    return wp.where(enter <= leave * 1.0000004, enter, MISS)


@wp.func
def intersect_leaf(bvh: TriangleBvh, first: int, count: int, r: ShearedRay, h: SurfaceHit,
                   any_hit: bool) -> SurfaceHit:
    """The nearest of leaf slots first .. first + count - 1 closer than h.t, recorded in h (every one of a
    leaf's few triangles is tested, ``any_hit`` or not)."""
    for k in range(first, first + count):
        tri = intersect_triangle(r, bvh.leaf_points[3 * k], bvh.leaf_points[3 * k + 1], bvh.leaf_points[3 * k + 2],
                                 h.t)
        if tri.t >= 0.0:
            h.found = True
            h.t = tri.t
            h.u = tri.u
            h.v = tri.v
            h.slot = k
    return h


@wp.func
def binary_query(bvh: TriangleBvh, root: int, r: ShearedRay, t_max: float, any_hit: bool) -> SurfaceHit:
    """bvh_query over a binary tree: both child boxes of an inner node are tested, the nearer child is taken
    next and the farther one goes onto a stack (with its triangle count, if it is a leaf) (Aila and Laine
    2009). Leaves fill ``found``, ``t``, ``u``, ``v`` and ``slot``."""
    h = SurfaceHit()
    h.t = t_max
    h.instance = -1
    stack = wp.vector(length=STACK_SIZE, dtype=wp.int32)
    stack_count = wp.vector(length=STACK_SIZE, dtype=wp.int32)
    depth = int(0)
    node = root
    count = int(0)
    while True:
        if node >= 0:
            m = bvh.nodes[node]
            t0 = box_entry(wp.vec3(m[0, 0], m[1, 0], m[2, 0]), wp.vec3(m[0, 1], m[1, 1], m[2, 1]), r, h.t)
            t1 = box_entry(wp.vec3(m[0, 2], m[1, 2], m[2, 2]), wp.vec3(m[0, 3], m[1, 3], m[2, 3]), r, h.t)
            kids = bvh.children[node]
            if t0 < MISS and t1 < MISS:
                near = wp.where(t0 <= t1, 0, 1)
                stack[depth] = kids[1 - near]
                stack_count[depth] = kids[3 - near]
                depth += 1
                node = kids[near]
                count = kids[2 + near]
                continue
            if t0 < MISS:
                node = kids[0]
                count = kids[2]
                continue
            if t1 < MISS:
                node = kids[1]
                count = kids[3]
                continue
        else:
            h = intersect_leaf(bvh, -node - 1, count, r, h, any_hit)
            if any_hit and h.found:
                return h
        if depth == 0:
            break
        depth -= 1
        node = stack[depth]
        count = stack_count[depth]
    return h


@wp.func
def order_pair(da: float, ra: int, ca: int, db: float, rb: int, cb: int):
    """Two (distance, reference, count) entries, the nearer first (branch-free: a compare and selects)."""
    swap = db < da
    return (wp.where(swap, db, da), wp.where(swap, rb, ra), wp.where(swap, cb, ca),
            wp.where(swap, da, db), wp.where(swap, ra, rb), wp.where(swap, ca, cb))


@wp.struct
class WideRay:
    """A ray's slab-test constants, each repeated over the four lanes of a wide node."""
    ox: wp.vec4
    oy: wp.vec4
    oz: wp.vec4
    ix: wp.vec4
    iy: wp.vec4
    iz: wp.vec4


@wp.func
def wide_ray(o: wp.vec3, inv_d: wp.vec3) -> WideRay:
    w = WideRay()
    w.ox = wp.vec4(o[0])
    w.oy = wp.vec4(o[1])
    w.oz = wp.vec4(o[2])
    w.ix = wp.vec4(inv_d[0])
    w.iy = wp.vec4(inv_d[1])
    w.iz = wp.vec4(inv_d[2])
    return w


@wp.struct
class WideVisit:
    """A wide node's children in order of entry distance: distances ``d`` (MISS for one the ray does not meet),
    references ``r`` and counts ``c`` (scalars, not vectors: faster on the CPU, docs/decisions.md)."""
    d0: float
    d1: float
    d2: float
    d3: float
    r0: int
    r1: int
    r2: int
    r3: int
    c0: int
    c1: int
    c2: int
    c3: int


@wp.func
def lane_min(a: wp.vec4, b: wp.vec4) -> wp.vec4:
    """Per lane a < b ? a : b: one minps on x86. (wp.min is NaN-aware, a compare, an ordered-compare and two
    blends per lane on the CPU; the slab test makes no NaN: 1/d is finite and boxes are.)"""
    return wp.vec4(wp.where(a[0] < b[0], a[0], b[0]), wp.where(a[1] < b[1], a[1], b[1]),
                   wp.where(a[2] < b[2], a[2], b[2]), wp.where(a[3] < b[3], a[3], b[3]))


@wp.func
def lane_max(a: wp.vec4, b: wp.vec4) -> wp.vec4:
    """Per lane a > b ? a : b (maxps); see lane_min."""
    return wp.vec4(wp.where(a[0] > b[0], a[0], b[0]), wp.where(a[1] > b[1], a[1], b[1]),
                   wp.where(a[2] > b[2], a[2], b[2]), wp.where(a[3] > b[3], a[3], b[3]))


@wp.func
def visit_wide(b: NODE4, k: CHILDREN4, w: WideRay, t_max: float) -> WideVisit:
    """The four child boxes of a wide node slab-tested as vec4s within [0, t_max], and the children sorted by
    where the ray enters them (a five-comparison sorting network, branch-free)."""
    x0 = wp.cw_mul(b[0] - w.ox, w.ix)
    y0 = wp.cw_mul(b[1] - w.oy, w.iy)
    z0 = wp.cw_mul(b[2] - w.oz, w.iz)
    x1 = wp.cw_mul(b[3] - w.ox, w.ix)
    y1 = wp.cw_mul(b[4] - w.oy, w.iy)
    z1 = wp.cw_mul(b[5] - w.oz, w.iz)
    enter = lane_max(lane_max(lane_min(x0, x1), lane_min(y0, y1)), lane_max(lane_min(z0, z1), wp.vec4(0.0)))
    # The exit grows by 1 + 2 gamma(3), as in box_entry.
    leave = lane_min(lane_min(lane_max(x0, x1), lane_max(y0, y1)), lane_min(lane_max(z0, z1), wp.vec4(t_max)))
    leave = leave * 1.0000004
    d0 = wp.where(enter[0] <= leave[0], enter[0], MISS)
    d1 = wp.where(enter[1] <= leave[1], enter[1], MISS)
    d2 = wp.where(enter[2] <= leave[2], enter[2], MISS)
    d3 = wp.where(enter[3] <= leave[3], enter[3], MISS)
    r0 = k[0]
    r1 = k[1]
    r2 = k[2]
    r3 = k[3]
    c0 = k[4]
    c1 = k[5]
    c2 = k[6]
    c3 = k[7]
    # Sorting network on four: (0,1) (2,3) (0,2) (1,3) (1,2).
    d0, r0, c0, d1, r1, c1 = order_pair(d0, r0, c0, d1, r1, c1)
    d2, r2, c2, d3, r3, c3 = order_pair(d2, r2, c2, d3, r3, c3)
    d0, r0, c0, d2, r2, c2 = order_pair(d0, r0, c0, d2, r2, c2)
    d1, r1, c1, d3, r3, c3 = order_pair(d1, r1, c1, d3, r3, c3)
    d1, r1, c1, d2, r2, c2 = order_pair(d1, r1, c1, d2, r2, c2)
    v = WideVisit()
    v.d0 = d0
    v.d1 = d1
    v.d2 = d2
    v.d3 = d3
    v.r0 = r0
    v.r1 = r1
    v.r2 = r2
    v.r3 = r3
    v.c0 = c0
    v.c1 = c1
    v.c2 = c2
    v.c3 = c3
    return v


def wide_walk(Leaves, intersect_leaves):
    """A walk of a wide tree (bvh.WideBvh), written once and made here for each kind of leaf: ``Leaves`` is the
    struct the leaves' items live in and ``intersect_leaves(leaves, first, count, r, h, any_hit)`` the Warp
    function that tests leaf slots first .. first + count - 1 against the ray and records the nearest hit in h
    (triangles of a mesh, or instances of the top level). A Warp function can neither recurse nor take a
    function as an argument, and a stack handed to a helper would be copied (Warp passes by value), so the walk
    is a closure over its leaf test.

    At each node the children met (visit_wide) are taken nearest first, the others going onto the stack
    farthest first, so that they come back nearest first; a stacked child that the ray enters beyond the
    nearest hit found since is skipped. With ``any_hit`` the walk ends at the first hit."""

    @wp.func
    def walk(leaves: Leaves, nodes: wp.array(dtype=NODE4), children: wp.array(dtype=CHILDREN4), root: int,
             r: ShearedRay, t_max: float, any_hit: bool) -> SurfaceHit:
        h = SurfaceHit()
        h.t = t_max
        h.instance = -1
        stack = wp.vector(length=WIDE_STACK_SIZE, dtype=wp.int32)
        stack_count = wp.vector(length=WIDE_STACK_SIZE, dtype=wp.int32)
        stack_enter = wp.vector(length=WIDE_STACK_SIZE, dtype=wp.float32)
        depth = int(0)
        node = root
        count = int(0)
        w = wide_ray(r.o, r.inv_d)
        while True:
            if node >= 0:
                v = visit_wide(nodes[node], children[node], w, h.t)
                # Each is written, and kept (the top moves up) only if the ray meets it.
                stack[depth] = v.r3
                stack_count[depth] = v.c3
                stack_enter[depth] = v.d3
                depth += wp.where(v.d3 < MISS, 1, 0)
                stack[depth] = v.r2
                stack_count[depth] = v.c2
                stack_enter[depth] = v.d2
                depth += wp.where(v.d2 < MISS, 1, 0)
                stack[depth] = v.r1
                stack_count[depth] = v.c1
                stack_enter[depth] = v.d1
                depth += wp.where(v.d1 < MISS, 1, 0)
                if v.d0 < MISS:
                    node = v.r0
                    count = v.c0
                    continue
            else:
                h = wp.static(intersect_leaves)(leaves, -node - 1, count, r, h, any_hit)
                if any_hit and h.found:
                    return h
            while depth > 0 and stack_enter[depth - 1] > h.t:
                depth -= 1
            if depth == 0:
                break
            depth -= 1
            node = stack[depth]
            count = stack_count[depth]
        return h

    return walk


triangle_walk = wide_walk(TriangleBvh, intersect_leaf)
"""The wide walk of a mesh's tree: its leaves are triangles."""


@wp.func
def bvh_query(bvh: TriangleBvh, root: int, o: wp.vec3, d: wp.vec3, t_max: float, any_hit: bool,
              wide: bool) -> SurfaceHit:
    """The nearest triangle of the mesh whose tree starts at node ``root``, along o + t d, t in [0, t_max), or
    with ``any_hit`` the first one found (``instance`` is left -1). ``wide`` (a compile-time constant,
    Features.wide_bvh) says which of the tree's layouts to walk."""
    r = shear_ray(o, d)
    h = SurfaceHit()
    if wide:
        h = triangle_walk(bvh, bvh.wide_nodes, bvh.wide_children, root, r, t_max, any_hit)
    else:
        h = binary_query(bvh, root, r, t_max, any_hit)
    if h.found:
        h.face = bvh.leaf_triangles[h.slot]
        p0 = bvh.leaf_points[3 * h.slot]
        h.normal = wp.normalize(wp.cross(bvh.leaf_points[3 * h.slot + 1] - p0, bvh.leaf_points[3 * h.slot + 2] - p0))
    return h


@wp.func
def instance_hit(inst: InstanceSet, i: int, o: wp.vec3, d: wp.vec3, h: SurfaceHit, any_hit: bool,
                 wide: bool) -> SurfaceHit:
    """``h``, or instance i's nearest hit where it is closer: its mesh walked in object space (the ray moved by
    the instance's inverse transform), bounded by h.t, the hit's normal brought back to world space (unless
    ``any_hit``, a compile-time constant: shadow rays need no normal)."""
    m = inst.to_object[i]
    qi = bvh_query(inst.bvh, inst.mesh_root[inst.instance_mesh[i]], wp.transform_point(m, o),
                   wp.transform_vector(m, d), h.t, any_hit, wide)
    if qi.found and qi.t < h.t:
        qi.instance = i
        if not any_hit:  # a shadow ray asks only whether it was hit
            qi.normal = wp.normalize(normal_matrix(m) @ qi.normal)
        return qi
    return h


@wp.func
def instance_leaf(inst: InstanceSet, first: int, count: int, r: ShearedRay, h: SurfaceHit,
                  any_hit: bool) -> SurfaceHit:
    """The instances in the wide top level's leaf slots first .. first + count - 1."""
    for k in range(first, first + count):
        h = instance_hit(inst, inst.top_items[k], r.o, r.d, h, any_hit, True)
        if any_hit and h.found:
            return h
    return h


instance_walk = wide_walk(InstanceSet, instance_leaf)
"""The wide walk of the top level: its leaves are instances."""


@wp.func
def binary_instance_query(inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, any_hit: bool) -> SurfaceHit:
    """The instances along the ray through Warp's top-level BVH (``inst.tlas``), which visits them in no
    particular order, each one's binary tree walked in object space and bounded by the best t so far. Warp's
    query measures distance along the normalized direction; the closest-hit queries' d is a unit vector, the
    shadow rays' is not."""
    h = SurfaceHit()
    h.t = t_max
    h.instance = -1
    scale = wp.where(any_hit, wp.length(d), 1.0)
    query = wp.bvh_query_ray(inst.tlas, o, d)
    i = int(0)
    while wp.bvh_query_next(query, i, h.t * scale):
        h = instance_hit(inst, i, o, d, h, any_hit, False)
        if any_hit and h.found:
            return h
    return h


@wp.func
def instance_query(inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, any_hit: bool,
                   wide: bool) -> SurfaceHit:
    """The nearest instanced triangle along o + t d, t in [0, t_max) (t in units of |d|), or with ``any_hit``
    the first one found; ``wide`` (compile-time, Features.wide_bvh) picks our wide top level or Warp's."""
    if wide:
        return instance_walk(inst, inst.top_nodes, inst.top_children, 0, box_ray(o, d), t_max, any_hit)
    return binary_instance_query(inst, o, d, t_max, any_hit)


@wp.func
def closest_hit(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float,
                instanced: bool, wide: bool, points: bool) -> SurfaceHit:
    """The nearest surface along the ray (unit d) within t_max. ``instanced``, ``wide`` and ``points`` are
    compile-time constants (Features)."""
    h = bvh_query(geo.bvh, 0, o, d, t_max, False, wide)
    if instanced:
        hi = instance_query(inst, o, d, h.t, False, wide)
        if hi.found:
            h = hi
    if points:
        hp = points_query(geo.point_cloud, o, d, h.t, False)
        if hp.found:
            h = hp
    return h


@wp.func
def occluded(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, instanced: bool,
             wide: bool, points: bool) -> bool:
    """Whether anything lies on the ray before t_max (in units of |d|): shadow rays."""
    if bvh_query(geo.bvh, 0, o, d, t_max, True, wide).found:
        return True
    if instanced:
        if instance_query(inst, o, d, t_max, True, wide).found:
            return True
    if points:
        length = wp.length(d)
        return points_query(geo.point_cloud, o, d / length, t_max * length, True).found
    return False
