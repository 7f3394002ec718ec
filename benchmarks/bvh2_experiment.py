"""Tried and dropped: a BVH traversal of our own against Warp's ``mesh_query_ray`` on the CPU (README, levers).

    .venv/bin/python benchmarks/bvh2_experiment.py cornell.npz sun_room.npz many_lights.npz

(scenes exported with ``benchmarks/render_blend.py blend_scenes/bench/NAME.blend out --npz NAME.npz``).
For each scene: random rays from the middle of its bounds, one CPU thread, closest hit only; our BVH2 (child
boxes in the parent, near child first, Woop, Benthin and Wald's watertight test with its per-ray constants
computed once, and a division only for a closer hit) against Warp's SAH tree with leaves of 2 and of 4.
Both must find the same hits and the same sum of distances. Measured: +9 to +40 % rays/s, too little to
carry a second builder and traversal; the renderer keeps Warp's (with leaves of 2 for small meshes).
"""

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import warp as wp  # noqa: E402

from addon.kernels import Scene  # noqa: E402
from addon.kernels.device import init_warp  # noqa: E402

BINS = 16
TRAVERSAL_COST = 1.0
LEAF_MAX = 2


def build(v, t):
    """A binned-SAH BVH2 (16 bins, leaves of at most LEAF_MAX triangles, built node by node in numpy). Each
    inner node stores both children's boxes (L0/H0, L1/H1) and their references C: >= 0 an inner node, < 0 a
    leaf -(start * 8 + count) - 1 into the reordered triangles."""
    tri = v[t]  # (N,3,3)
    lo_t = tri.min(1)
    hi_t = tri.max(1)
    cen = 0.5 * (lo_t + hi_t)
    lo0, hi0, lo1, hi1, child = [], [], [], [], []  # per internal node

    def area(lo, hi):
        d = np.maximum(hi - lo, 0)
        return d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0]

    leaves = []  # the triangle indices of each leaf, in the order they are made

    def rec(idx):
        # (reference, lower, upper): >= 0 an inner node's index, < 0 a leaf -(leaf index + 1)
        n = len(idx)
        blo = lo_t[idx].min(0)
        bhi = hi_t[idx].max(0)
        if n <= LEAF_MAX:
            leaves.append(idx)
            return -len(leaves), blo, bhi
        c = cen[idx]
        clo = c.min(0)
        chi = c.max(0)
        best = (np.inf, None, None)
        for ax in range(3):
            ext = chi[ax] - clo[ax]
            if ext <= 0:
                continue
            b = np.minimum(((c[:, ax] - clo[ax]) / ext * BINS).astype(int), BINS - 1)
            cnt = np.bincount(b, minlength=BINS)
            blo_b = np.full((BINS, 3), np.inf)
            bhi_b = np.full((BINS, 3), -np.inf)
            for k in range(3):
                np.minimum.at(blo_b[:, k], b, lo_t[idx, k])
                np.maximum.at(bhi_b[:, k], b, hi_t[idx, k])
            # prefix / suffix
            lc = np.cumsum(cnt)[:-1]
            rc = np.cumsum(cnt[::-1])[::-1][1:]
            llo = np.minimum.accumulate(blo_b)[:-1]
            lhi = np.maximum.accumulate(bhi_b)[:-1]
            rlo = np.minimum.accumulate(blo_b[::-1])[::-1][1:]
            rhi = np.maximum.accumulate(bhi_b[::-1])[::-1][1:]
            cost = np.where((lc > 0) & (rc > 0), area(llo, lhi) * lc + area(rlo, rhi) * rc, np.inf)
            k = int(np.argmin(cost))
            if cost[k] < best[0]:
                best = (cost[k], ax, b <= k)
        if best[1] is None:
            left = np.zeros(n, bool)
            left[: n // 2] = True
        else:
            left = best[2]
            leaf_cost = area(blo, bhi) * n
            if best[0] >= leaf_cost - TRAVERSAL_COST * area(blo, bhi) and n <= 4:
                leaves.append(idx)
                return -len(leaves), blo, bhi
        me = len(child)
        lo0.append(None)
        hi0.append(None)
        lo1.append(None)
        hi1.append(None)
        child.append(None)
        a, alo, ahi = rec(idx[left])
        b_, blo2, bhi2 = rec(idx[~left])
        lo0[me], hi0[me], lo1[me], hi1[me] = alo, ahi, blo2, bhi2
        child[me] = (a, b_)
        return me, blo, bhi

    root, rlo, rhi = rec(np.arange(len(t)))
    # The leaves' triangles, concatenated, are the order the traversal reads them in.
    leaf_start = np.cumsum([0] + [len(leaf) for leaf in leaves])
    tri_order = np.concatenate(leaves)
    L0 = np.array(lo0 or [rlo], np.float32)
    H0 = np.array(hi0 or [rhi], np.float32)
    L1 = np.array(lo1 or [rlo], np.float32)
    H1 = np.array(hi1 or [rhi], np.float32)
    # Children: an inner node >= 0; a leaf -(start * 8 + count) - 1 (count <= 7).
    def enc(c):
        if c >= 0:
            return c
        li = -c - 1
        return -(int(leaf_start[li]) * 8 + len(leaves[li])) - 1
    C = np.array([[enc(a), enc(b)] for a, b in child] or [[enc(root), enc(root)]], np.int32)
    return L0, H0, L1, H1, C, tri_order


@wp.func
def box_t(lo: wp.vec3, hi: wp.vec3, o: wp.vec3, inv: wp.vec3, tmax: float) -> float:
    t0 = wp.cw_mul(lo - o, inv)
    t1 = wp.cw_mul(hi - o, inv)
    tn = wp.min(t0, t1)
    tf = wp.max(t0, t1)
    a = wp.max(wp.max(tn[0], tn[1]), wp.max(tn[2], 0.0))
    b = wp.min(wp.min(tf[0], tf[1]), wp.min(tf[2], tmax))
    # The far distance grows by 1 + 2 gamma(3) so that rounding never culls a box the ray touches (pbrt-v4).
    if a <= b * 1.0000004:
        return a
    return 1.0e38


@wp.kernel(enable_backward=False)
def trace_own(L0: wp.array(dtype=wp.vec3), H0: wp.array(dtype=wp.vec3), L1: wp.array(dtype=wp.vec3),
          H1: wp.array(dtype=wp.vec3), C: wp.array(dtype=wp.vec2i), P: wp.array(dtype=wp.vec3),
          c: wp.vec3, ext: wp.vec3, n: int, out: wp.array(dtype=int), tsum: wp.array(dtype=float)):
    tid = wp.tid()
    st = wp.rand_init(123, tid)
    hits = int(0)
    acc = float(0.0)
    for i in range(n):
        # The same rays in both kernels (inline: a wp.func would advance a copy of the random state).
        o = c + wp.cw_mul(ext, wp.vec3(wp.randf(st) - 0.5, wp.randf(st) - 0.5, wp.randf(st) - 0.5)) * 0.9
        d = wp.normalize(wp.vec3(wp.randf(st) - 0.5, wp.randf(st) - 0.5, wp.randf(st) - 0.5))
        inv = wp.vec3(1.0 / d[0], 1.0 / d[1], 1.0 / d[2])
        # Woop per-ray constants
        ad = wp.vec3(wp.abs(d[0]), wp.abs(d[1]), wp.abs(d[2]))
        kz = int(0)
        if ad[1] > ad[0]:
            kz = 1
        if ad[2] > ad[kz]:
            kz = 2
        kx = (kz + 1) % 3
        ky = (kx + 1) % 3
        if d[kz] < 0.0:
            tmp = kx
            kx = ky
            ky = tmp
        sx = d[kx] / d[kz]
        sy = d[ky] / d[kz]
        sz = 1.0 / d[kz]
        best = float(1.0e30)
        stack = wp.vector(length=32, dtype=int)
        sp = int(0)
        node = int(0)
        while True:
            if node >= 0:
                ta = box_t(L0[node], H0[node], o, inv, best)
                tb = box_t(L1[node], H1[node], o, inv, best)
                ch = C[node]
                if ta < 1.0e38 and tb < 1.0e38:
                    if ta <= tb:
                        node = ch[0]
                        stack[sp] = ch[1]
                    else:
                        node = ch[1]
                        stack[sp] = ch[0]
                    sp += 1
                    continue
                if ta < 1.0e38:
                    node = ch[0]
                    continue
                if tb < 1.0e38:
                    node = ch[1]
                    continue
            else:
                code = -node - 1
                start = code // 8
                cnt = code - start * 8
                for k in range(start, start + cnt):
                    A = P[3 * k + 0] - o
                    B = P[3 * k + 1] - o
                    Cc = P[3 * k + 2] - o
                    ax_ = A[kx] - sx * A[kz]
                    ay_ = A[ky] - sy * A[kz]
                    bx_ = B[kx] - sx * B[kz]
                    by_ = B[ky] - sy * B[kz]
                    cx_ = Cc[kx] - sx * Cc[kz]
                    cy_ = Cc[ky] - sy * Cc[kz]
                    U = cx_ * by_ - cy_ * bx_
                    V = ax_ * cy_ - ay_ * cx_
                    W = bx_ * ay_ - by_ * ax_
                    if (U < 0.0 or V < 0.0 or W < 0.0) and (U > 0.0 or V > 0.0 or W > 0.0):
                        continue
                    det = U + V + W
                    if det == 0.0:
                        continue
                    T = sz * (U * A[kz] + V * B[kz] + W * Cc[kz])
                    # t = T / det in (0, best)
                    if det > 0.0:
                        if T < 0.0 or T >= best * det:
                            continue
                    else:
                        if T > 0.0 or T <= best * det:
                            continue
                    best = T / det
            if sp == 0:
                break
            sp -= 1
            node = stack[sp]
        if best < 1.0e30:
            hits += 1
            acc += best
    out[tid] = hits
    tsum[tid] = acc


@wp.kernel(enable_backward=False)
def trace_warp(mesh: wp.uint64, c: wp.vec3, ext: wp.vec3, n: int, out: wp.array(dtype=int),
               tsum: wp.array(dtype=float)):
    tid = wp.tid()
    st = wp.rand_init(123, tid)
    hits = int(0)
    acc = float(0.0)
    for i in range(n):
        # The same rays in both kernels (inline: a wp.func would advance a copy of the random state).
        o = c + wp.cw_mul(ext, wp.vec3(wp.randf(st) - 0.5, wp.randf(st) - 0.5, wp.randf(st) - 0.5)) * 0.9
        d = wp.normalize(wp.vec3(wp.randf(st) - 0.5, wp.randf(st) - 0.5, wp.randf(st) - 0.5))
        q = wp.mesh_query_ray(mesh, o, d, 1e30)
        if q.result:
            hits += 1
            acc += q.t
    out[tid] = hits
    tsum[tid] = acc


def main(paths: list[str]) -> None:
    init_warp()
    for path in paths:
        s = Scene.load_npz(path)
        v = s.vertices.astype(np.float32)
        t = s.triangles.astype(np.int32)
        tb = time.perf_counter()
        L0, H0, L1, H1, C, order = build(v, t)
        tb = time.perf_counter() - tb
        P = v[t[order]].reshape(-1, 3)

        def A(a, dt):
            return wp.array(a, dtype=dt, device="cpu")

        lo, hi = v.min(0), v.max(0)
        cc, ex = wp.vec3(*((lo + hi) / 2)), wp.vec3(*(hi - lo))
        out = wp.zeros(1024, dtype=int, device="cpu")
        ts = wp.zeros(1024, dtype=float, device="cpu")
        n = 200
        args = [A(L0, wp.vec3), A(H0, wp.vec3), A(L1, wp.vec3), A(H1, wp.vec3), A(C, wp.vec2i), A(P, wp.vec3),
                cc, ex]
        wp.launch(trace_own, 1024, args + [2, out, ts], device="cpu")
        t0 = time.perf_counter()
        wp.launch(trace_own, 1024, args + [n, out, ts], device="cpu")
        wp.synchronize()
        own = 1024 * n / (time.perf_counter() - t0)
        hits, tsum = int(out.numpy().sum()), float(ts.numpy().sum())
        line = f"{os.path.basename(path)}: own BVH2 {own / 1e6:.2f} M rays/s ({len(C)} nodes, built in {tb:.2f} s)"
        for leaf in (2, 4):
            mesh = wp.Mesh(A(v, wp.vec3), A(t.ravel(), wp.int32), bvh_leaf_size=leaf)
            wp.launch(trace_warp, 1024, [mesh.id, cc, ex, 2, out, ts], device="cpu")
            t0 = time.perf_counter()
            wp.launch(trace_warp, 1024, [mesh.id, cc, ex, n, out, ts], device="cpu")
            wp.synchronize()
            rate = 1024 * n / (time.perf_counter() - t0)
            same = hits == int(out.numpy().sum()) and abs(tsum - float(ts.numpy().sum())) <= 1e-4 * abs(tsum)
            agree = "same hits" if same else "HITS DIFFER"
            line += f"; Warp leaf {leaf} {rate / 1e6:.2f} M rays/s ({agree})"
        print(line, flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
