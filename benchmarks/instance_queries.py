"""How many instance meshes a ray queries through the top-level BVH (traversal.closest_hit's loop), for the
camera rays of a scene and for one bounced ray from each of their hits: whether ordering the top-level
traversal (near instances first) could save mesh queries.

    .venv/bin/python benchmarks/instance_queries.py instanced.npz

(the scene exported with ``benchmarks/render_blend.py blend_scenes/bench/instanced.blend out --npz
instanced.npz``). One CPU launch, pixel centres, bounced directions uniform over the hemisphere facing back
towards the camera ray's side.
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import warp as wp  # noqa: E402

from addon.kernels import Scene  # noqa: E402
from addon.kernels.bvh import uses_wide_bvh  # noqa: E402
from addon.kernels.camera import CameraParams, generate_camera_ray  # noqa: E402
from addon.kernels.device import init_warp  # noqa: E402
from addon.kernels.traversal import InstanceSet, bvh_query  # noqa: E402
from addon.kernels.upload import upload_scene  # noqa: E402
from addon.kernels.validate import sanitize_scene  # noqa: E402


@wp.func
def queried(inst: InstanceSet, o: wp.vec3, d: wp.vec3, wide: bool) -> wp.vec2:
    """(instance meshes queried, nearest t) along one ray, as closest_hit visits them."""
    best = float(1.0e30)
    query = wp.bvh_query_ray(inst.tlas, o, d)
    i = int(0)
    n = int(0)
    while wp.bvh_query_next(query, i, best):
        m = inst.to_object[i]
        q = bvh_query(inst.bvh, inst.mesh_root[inst.instance_mesh[i]], wp.transform_point(m, o),
                      wp.transform_vector(m, d), best, False, wide)
        n += 1
        if q.found and q.t < best:
            best = q.t
    return wp.vec2(float(n), best)


@wp.kernel(enable_backward=False)
def count(inst: InstanceSet, cam: CameraParams, w: int, h: int, camera_queries: wp.array(dtype=float),
          bounce_queries: wp.array(dtype=float), wide: bool):
    tid = wp.tid()
    ray = generate_camera_ray(cam, tid % w, tid // w, w, h, 0.5, 0.5, 0.5, 0.5, False, False)
    first = queried(inst, ray.origin, ray.direction, wide)
    camera_queries[tid] = first[0]
    bounce_queries[tid] = -1.0
    if first[1] < 1.0e30:
        rng = wp.rand_init(7, tid)
        d = wp.sample_unit_sphere_surface(rng)
        if wp.dot(d, ray.direction) > 0.0:
            d = -d
        bounce_queries[tid] = queried(inst, ray.origin + first[1] * ray.direction + 1.0e-3 * d, d, wide)[0]


def main(path: str) -> None:
    init_warp()
    scene, _ = sanitize_scene(Scene.load_npz(path))
    wide = uses_wide_bvh("cpu")
    dscene = upload_scene(scene, "cpu", wide_bvh=wide)
    n = scene.width * scene.height
    cam = wp.zeros(n, dtype=float, device="cpu")
    bounce = wp.zeros(n, dtype=float, device="cpu")
    wp.launch(count, n, [dscene.instances, dscene.camera, scene.width, scene.height, cam, bounce, wide], device="cpu")
    c, b = cam.numpy(), bounce.numpy()
    b = b[b >= 0]
    print(f"{len(scene.instances)} instances: camera rays query {c.mean():.2f} instance meshes on average "
          f"(max {c.max():.0f}); bounced rays {b.mean():.2f} (90th percentile {np.percentile(b, 90):.0f}, "
          f"max {b.max():.0f})")


if __name__ == "__main__":
    main(sys.argv[1])
