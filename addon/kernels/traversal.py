"""Ray queries over the whole scene, through BVH traversals of our own (:func:`bvh_query`, over bvh.py's
layouts of the trees Warp builds): the flattened world-space mesh and, where the scene has them, instances (a
top-level BVH over instance bounds, then each unique mesh's tree, rays moved into object space). Each tree is
binary, or collapsed to a BVH4 (bvh.WIDE_BVH per kind of device, Features.wide_bvh in the kernel): with wide
trees the top level is ours too (:func:`instance_query`, nearest instance first), with binary ones Warp's.

The object-space ray keeps the world direction's scale (it is not renormalized), so ``t`` is the same world
distance in every instance and the closest hit over all of them is a plain minimum. Warp's top-level query
visits candidates in no particular order; each mesh query is bounded by the best t so far. The binary stack
holds 32 entries, as Warp's does (the wide one what a collapsed tree of that depth needs); bvh.py refuses a
deeper tree and upload.py builds that mesh's with SAH instead, which stops splitting in time
(../shared/docs/warp.md).
"""

from __future__ import annotations

import warp as wp

from .bvh import CHILDREN4, NODE, NODE4, STACK_SIZE, WIDE_STACK_SIZE
from .offset import GAMMA_7, SQRT_3, barycentric_point, max_abs

MISS = wp.constant(1.0e38)
"""box_entry's answer for a box the ray misses within its interval."""


@wp.struct
class TriangleBvh:
    """One or more meshes' trees, concatenated (each mesh's root is a node index): binary (bvh.FlatBvh, in
    ``nodes`` and ``children``) or wide (bvh.WideBvh, in ``wide_nodes`` and ``wide_children``), as
    upload.WIDE_BVH chooses for the device; the other pair holds one unused element."""
    nodes: wp.array(dtype=NODE)
    children: wp.array(dtype=wp.vec4i)
    """Per inner node: child 0, child 1 (>= 0 an inner node, < 0 a leaf -(first slot) - 1), their counts."""
    wide_nodes: wp.array(dtype=NODE4)
    wide_children: wp.array(dtype=CHILDREN4)
    """Per wide node: four references (as in ``children``), then their counts."""
    leaf_points: wp.array(dtype=wp.vec3)
    """Three vertices per leaf slot, so that a leaf's triangles are read without lookups."""
    leaf_triangles: wp.array(dtype=wp.int32)
    """The triangle in each leaf slot, numbered within its mesh."""


@wp.struct
class Geometry:
    bvh: TriangleBvh
    """The world mesh's tree, whose root is node 0."""
    points: wp.array(dtype=wp.vec3)
    indices: wp.array(dtype=wp.int32)
    vertex_normals: wp.array(dtype=wp.vec3)
    """One per vertex of ``points`` (smooth shading; zero: the triangle's own); a placeholder when all faces are
    flat."""
    triangle_material: wp.array(dtype=wp.int32)


@wp.struct
class InstanceSet:
    tlas: wp.uint64
    """Warp's BVH over the instances' world bounds, walked by the binary traversal (0 with a wide one)."""
    top_nodes: wp.array(dtype=NODE4)
    top_children: wp.array(dtype=CHILDREN4)
    """The same bounds' wide tree (bvh.WideBvh), walked by the wide traversal (one unused node otherwise)."""
    top_items: wp.array(dtype=wp.int32)
    """The instance in each of the wide tree's leaf slots."""
    count: int
    bvh: TriangleBvh
    """Every unique mesh's tree."""
    mesh_root: wp.array(dtype=wp.int32)
    """Each unique mesh's root node in ``bvh``."""
    mesh_triangle_start: wp.array(dtype=wp.int32)
    instance_mesh: wp.array(dtype=wp.int32)
    to_world: wp.array(dtype=wp.mat44)
    to_object: wp.array(dtype=wp.mat44)
    material_start: wp.array(dtype=wp.int32)
    materials: wp.array(dtype=wp.int32)
    triangle_slot: wp.array(dtype=wp.int32)
    indices: wp.array(dtype=wp.int32)
    """Three per triangle of every unique mesh (as ``mesh_triangle_start`` numbers them): its vertices among all
    meshes' ``vertex_normals``; a placeholder when all faces are flat."""
    vertex_normals: wp.array(dtype=wp.vec3)


@wp.struct
class SurfaceHit:
    found: bool
    t: float
    u: float
    v: float
    face: int
    """Triangle index in the world mesh, or in its instance's mesh."""
    slot: int
    """The triangle's leaf slot in its TriangleBvh (where its vertices are)."""
    instance: int
    """-1 for the world mesh."""
    normal: wp.vec3
    """Unit geometric normal in world space, oriented by the triangle's winding."""


@wp.func
def normal_matrix(to_object: wp.mat44) -> wp.mat33:
    """Normals transform by the inverse transpose of the object-to-world matrix: the transpose of the
    world-to-object matrix's 3 x 3 part."""
    m = to_object
    return wp.transpose(wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2]))


@wp.struct
class ShearedRay:
    """A ray's constants for the slab test (1/d) and for Woop, Benthin and Wald's watertight triangle test
    ("Watertight Ray/Triangle Intersection", JCGT 2013): kz is d's largest axis, kx and ky the others in an
    order that keeps the triangle's winding, and the shear (sx, sy, sz) maps d to +z."""
    o: wp.vec3
    inv_d: wp.vec3
    kx: int
    ky: int
    kz: int
    sx: float
    sy: float
    sz: float


@wp.func
def inverse_direction(d: wp.vec3) -> wp.vec3:
    """1/d for the slab tests. A zero component would give 0 * inf = NaN there; a tiny one gives +-inf, as in
    Warp."""
    return wp.vec3(1.0 / wp.where(d[0] == 0.0, 1.0e-20, d[0]), 1.0 / wp.where(d[1] == 0.0, 1.0e-20, d[1]),
                   1.0 / wp.where(d[2] == 0.0, 1.0e-20, d[2]))


@wp.func
def shear_ray(o: wp.vec3, d: wp.vec3) -> ShearedRay:
    r = ShearedRay()
    r.o = o
    r.inv_d = inverse_direction(d)
    a = wp.vec3(wp.abs(d[0]), wp.abs(d[1]), wp.abs(d[2]))
    kz = int(0)
    if a[1] > a[0]:
        kz = 1
    if a[2] > a[kz]:
        kz = 2
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    if d[kz] < 0.0:
        swap = kx
        kx = ky
        ky = swap
    r.kx = kx
    r.ky = ky
    r.kz = kz
    r.sx = d[kx] / d[kz]
    r.sy = d[ky] / d[kz]
    r.sz = 1.0 / d[kz]
    return r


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
def edge_function(ax: float, ay: float, bx: float, by: float) -> float:
    """ax by - ay bx, recomputed in double precision where float32 gives exactly 0, so that a ray through an
    edge or a vertex is decided the same way by every triangle that shares it (Woop et al. 2013, 3.1)."""
    e = ax * by - ay * bx
    if e == 0.0:
        e = float(wp.float64(ax) * wp.float64(by) - wp.float64(ay) * wp.float64(bx))
    return e


@wp.struct
class TriangleHit:
    t: float
    u: float
    v: float


@wp.func
def intersect_triangle(r: ShearedRay, p0: wp.vec3, p1: wp.vec3, p2: wp.vec3, t_max: float) -> TriangleHit:
    """The watertight test (Woop et al. 2013): t in [0, t_max) and the barycentrics of p0 (u) and p1 (v), or
    t = -1. The division is done only for a hit closer than t_max."""
    h = TriangleHit()
    h.t = -1.0
    a = p0 - r.o
    b = p1 - r.o
    c = p2 - r.o
    ax = a[r.kx] - r.sx * a[r.kz]
    ay = a[r.ky] - r.sy * a[r.kz]
    bx = b[r.kx] - r.sx * b[r.kz]
    by = b[r.ky] - r.sy * b[r.kz]
    cx = c[r.kx] - r.sx * c[r.kz]
    cy = c[r.ky] - r.sy * c[r.kz]
    u = edge_function(cx, cy, bx, by)
    v = edge_function(ax, ay, cx, cy)
    w = edge_function(bx, by, ax, ay)
    if (u < 0.0 or v < 0.0 or w < 0.0) and (u > 0.0 or v > 0.0 or w > 0.0):
        return h
    det = u + v + w
    if det == 0.0:
        return h
    t_scaled = r.sz * (u * a[r.kz] + v * b[r.kz] + w * c[r.kz])
    # t = t_scaled / det must lie in [0, t_max): compared without dividing, on det's side.
    if det > 0.0:
        if t_scaled < 0.0 or t_scaled >= t_max * det:
            return h
    else:
        if t_scaled > 0.0 or t_scaled <= t_max * det:
            return h
    inv_det = 1.0 / det
    h.t = t_scaled * inv_det
    h.u = u * inv_det
    h.v = v * inv_det
    return h


@wp.func
def intersect_leaf(bvh: TriangleBvh, first: int, count: int, r: ShearedRay, h: SurfaceHit) -> SurfaceHit:
    """The nearest of leaf slots first .. first + count - 1 closer than h.t, recorded in h."""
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
            h = intersect_leaf(bvh, -node - 1, count, r, h)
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
    references ``r`` and counts ``c`` (scalars: as vectors, the traversal was 3-4 % slower on the CPU)."""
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


@wp.func
def wide_query(bvh: TriangleBvh, root: int, r: ShearedRay, t_max: float, any_hit: bool) -> SurfaceHit:
    """bvh_query over a wide tree (bvh.WideBvh): at each node the children met (visit_wide) are taken nearest
    first, the others going onto the stack farthest first, so that they come back nearest first."""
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
            v = visit_wide(bvh.wide_nodes[node], bvh.wide_children[node], w, h.t)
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
            h = intersect_leaf(bvh, -node - 1, count, r, h)
            if any_hit and h.found:
                return h
        # A stacked child the ray enters beyond the nearest hit found since is skipped.
        while depth > 0 and stack_enter[depth - 1] > h.t:
            depth -= 1
        if depth == 0:
            break
        depth -= 1
        node = stack[depth]
        count = stack_count[depth]
    return h


@wp.func
def bvh_query(bvh: TriangleBvh, root: int, o: wp.vec3, d: wp.vec3, t_max: float, any_hit: bool,
              wide: bool) -> SurfaceHit:
    """The nearest triangle of the mesh whose tree starts at node ``root``, along o + t d, t in [0, t_max), or
    with ``any_hit`` the first one found (``instance`` is left -1). ``wide`` (a compile-time constant,
    Features.wide_bvh) says which of the tree's layouts to walk."""
    r = shear_ray(o, d)
    h = SurfaceHit()
    if wide:
        h = wide_query(bvh, root, r, t_max, any_hit)
    else:
        h = binary_query(bvh, root, r, t_max, any_hit)
    if h.found:
        h.face = bvh.leaf_triangles[h.slot]
        p0 = bvh.leaf_points[3 * h.slot]
        h.normal = wp.normalize(wp.cross(bvh.leaf_points[3 * h.slot + 1] - p0, bvh.leaf_points[3 * h.slot + 2] - p0))
    return h


@wp.func
def instance_query(inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, any_hit: bool) -> SurfaceHit:
    """The nearest instanced triangle along o + t d, t in [0, t_max) (t in units of |d|), or with ``any_hit`` the
    first one found: a walk of the wide top-level tree (nearest instance boxes first, each bounded by the best
    t so far), and at each instance met a wide walk of its mesh's tree in object space. The walk is
    wide_query's but for its leaves (instances instead of triangles): Warp functions cannot recurse or take a
    function to call at the leaves, and a stack passed to a helper would be copied (Warp passes by value)."""
    w = wide_ray(o, inverse_direction(d))  # boxes only: no triangle-test constants
    h = SurfaceHit()
    h.t = t_max
    h.instance = -1
    stack = wp.vector(length=WIDE_STACK_SIZE, dtype=wp.int32)
    stack_count = wp.vector(length=WIDE_STACK_SIZE, dtype=wp.int32)
    stack_enter = wp.vector(length=WIDE_STACK_SIZE, dtype=wp.float32)
    depth = int(0)
    node = int(0)
    count = int(0)
    while True:
        if node >= 0:
            v = visit_wide(inst.top_nodes[node], inst.top_children[node], w, h.t)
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
            first = -node - 1
            for k in range(first, first + count):
                i = inst.top_items[k]
                m = inst.to_object[i]
                qi = bvh_query(inst.bvh, inst.mesh_root[inst.instance_mesh[i]], wp.transform_point(m, o),
                               wp.transform_vector(m, d), h.t, any_hit, True)
                if qi.found and qi.t < h.t:
                    h = qi
                    h.instance = i
                    h.normal = wp.normalize(normal_matrix(m) @ qi.normal)
                    if any_hit:
                        return h
        while depth > 0 and stack_enter[depth - 1] > h.t:
            depth -= 1
        if depth == 0:
            break
        depth -= 1
        node = stack[depth]
        count = stack_count[depth]
    return h


@wp.func
def closest_hit(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float,
                instanced: bool, wide: bool) -> SurfaceHit:
    """The nearest surface along the ray (unit d) within t_max. ``instanced`` and ``wide`` are compile-time
    constants (Features)."""
    h = bvh_query(geo.bvh, 0, o, d, t_max, False, wide)
    if instanced and wide:
        hi = instance_query(inst, o, d, h.t, False)
        if hi.found:
            h = hi
    elif instanced:
        query = wp.bvh_query_ray(inst.tlas, o, d)
        i = int(0)
        while wp.bvh_query_next(query, i, h.t):
            m = inst.to_object[i]
            ol = wp.transform_point(m, o)
            dl = wp.transform_vector(m, d)
            qi = bvh_query(inst.bvh, inst.mesh_root[inst.instance_mesh[i]], ol, dl, h.t, False, wide)
            if qi.found and qi.t < h.t:
                h.found = True
                h.t = qi.t
                h.u = qi.u
                h.v = qi.v
                h.face = qi.face
                h.slot = qi.slot
                h.instance = i
                h.normal = wp.normalize(normal_matrix(m) @ qi.normal)
    return h


@wp.func
def occluded(geo: Geometry, inst: InstanceSet, o: wp.vec3, d: wp.vec3, t_max: float, instanced: bool,
             wide: bool) -> bool:
    """Whether anything lies on the ray before t_max (in units of |d|): shadow rays."""
    if bvh_query(geo.bvh, 0, o, d, t_max, True, wide).found:
        return True
    if instanced and wide:
        return instance_query(inst, o, d, t_max, True).found
    if instanced:
        query = wp.bvh_query_ray(inst.tlas, o, d)
        i = int(0)
        while wp.bvh_query_next(query, i, t_max * wp.length(d)):
            m = inst.to_object[i]
            if bvh_query(inst.bvh, inst.mesh_root[inst.instance_mesh[i]], wp.transform_point(m, o),
                         wp.transform_vector(m, d), t_max, True, wide).found:
                return True
    return False


@wp.func
def abs_row_sum(m: wp.mat44) -> float:
    """The largest row sum of |m| over the 3 x 3 part: how much m can stretch a per-component error."""
    r0 = wp.abs(m[0, 0]) + wp.abs(m[0, 1]) + wp.abs(m[0, 2])
    r1 = wp.abs(m[1, 0]) + wp.abs(m[1, 1]) + wp.abs(m[1, 2])
    r2 = wp.abs(m[2, 0]) + wp.abs(m[2, 1]) + wp.abs(m[2, 2])
    return wp.max(r0, wp.max(r1, r2))


@wp.func
def hit_position(geo: Geometry, inst: InstanceSet, h: SurfaceHit):
    """World-space hit point rebuilt from barycentrics, and its error bound (offset.py); for an instance,
    rebuilt in object space and transformed, with the transform's own rounding added."""
    if h.instance < 0:
        return barycentric_point(geo.bvh.leaf_points[3 * h.slot + 0], geo.bvh.leaf_points[3 * h.slot + 1],
                                 geo.bvh.leaf_points[3 * h.slot + 2], h.u, h.v)
    p0 = inst.bvh.leaf_points[3 * h.slot + 0]
    p1 = inst.bvh.leaf_points[3 * h.slot + 1]
    p2 = inst.bvh.leaf_points[3 * h.slot + 2]
    pl, el = barycentric_point(p0, p1, p2, h.u, h.v)
    m = inst.to_world[h.instance]
    p = wp.transform_point(m, pl)
    error = el * abs_row_sum(m) + SQRT_3 * GAMMA_7 * 4.0 * (max_abs(p) + abs_row_sum(m) * max_abs(pl))
    return p, error


@wp.func
def hit_material(geo: Geometry, inst: InstanceSet, h: SurfaceHit) -> int:
    if h.instance < 0:
        return geo.triangle_material[h.face]
    slot = inst.triangle_slot[inst.mesh_triangle_start[inst.instance_mesh[h.instance]] + h.face]
    return inst.materials[inst.material_start[h.instance] + slot]


@wp.func
def hit_shading_normal(geo: Geometry, inst: InstanceSet, h: SurfaceHit, winding_sign: float, n: wp.vec3) -> wp.vec3:
    """The interpolated vertex normal in world space, turned to the side the ray arrived on, or the geometric
    normal ``n`` where the two disagree about that side (or the vertices' normals are zero: flat faces)."""
    ns = wp.vec3(0.0)
    if h.instance < 0:
        i = 3 * h.face
        ns = h.u * geo.vertex_normals[geo.indices[i]] + h.v * geo.vertex_normals[geo.indices[i + 1]] \
            + (1.0 - h.u - h.v) * geo.vertex_normals[geo.indices[i + 2]]
    else:
        i = 3 * (inst.mesh_triangle_start[inst.instance_mesh[h.instance]] + h.face)
        nl = h.u * inst.vertex_normals[inst.indices[i]] + h.v * inst.vertex_normals[inst.indices[i + 1]] \
            + (1.0 - h.u - h.v) * inst.vertex_normals[inst.indices[i + 2]]
        ns = normal_matrix(inst.to_object[h.instance]) @ nl
    length = wp.length(ns)
    if length <= 0.0:
        return n
    ns = ns * (winding_sign / length)
    if wp.dot(ns, n) <= 0.0:
        return n
    return ns
