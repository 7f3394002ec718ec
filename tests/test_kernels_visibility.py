"""Object visibility (geometry/visibility.py): a ray passes through what its kind does not see, and holdouts
cut transparent black holes. Each case is a scene whose image is known exactly without the hidden object."""

from __future__ import annotations

import dataclasses

import numpy as np

from addon.kernels import Renderer, Scene, render_progressive
from addon.kernels.integrator.features import features_of
from addon.kernels.scene import ALL_VISIBLE, OBJECT_VISIBILITY
from support.analytic_scenes import look_at_camera, plane_under_point_lights, uv_sphere

CAMERA, DIFFUSE, SHADOW, HOLDOUT = (OBJECT_VISIBILITY[k] for k in ("CAMERA", "DIFFUSE", "SHADOW", "HOLDOUT"))


def with_object(scene: Scene, vertices, triangles, material: int, flags: int) -> Scene:
    """``scene`` with one more object (its own triangles, of material ``material``) of visibility ``flags``;
    the scene's own triangles are object 0, seen by every ray."""
    v0 = len(scene.vertices)
    return dataclasses.replace(
        scene, vertices=np.vstack([scene.vertices, vertices]),
        triangles=np.vstack([scene.triangles, np.asarray(triangles) + v0]),
        triangle_material=np.r_[scene.triangle_material, np.full(len(triangles), material)],
        triangle_object=np.r_[np.zeros(len(scene.triangles), np.int32), np.ones(len(triangles), np.int32)],
        object_names=["scene", "object"], object_visibility=np.array([ALL_VISIBLE, flags], np.int32))


def render(scene: Scene, device, samples: int, max_bounces: int = 1) -> Renderer:
    r = Renderer(scene, device=device, max_bounces=max_bounces)
    render_progressive(r, samples=samples)
    return r


def quad(z: float, half: float = 30.0):
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], np.float32)
    return v, np.array([[0, 1, 2], [0, 2, 3]], np.int32)


def test_a_scene_without_flags_compiles_no_visibility():
    scene, _ = plane_under_point_lights(1)
    f = features_of(scene)
    assert not f.visibility and not f.holdout
    v, t = quad(3.0)
    f = features_of(with_object(scene, v, t, 0, ALL_VISIBLE))
    assert not f.visibility and not f.holdout


def test_shadow_rays_pass_what_casts_no_shadow(device):
    # A plane lit by point lights 0.6 m to 1.5 m above it (direct light only: exact image), under a sheet at
    # 0.3 m that only diffuse rays see (camera and shadow rays pass it): the image without the sheet.
    scene, _ = plane_under_point_lights(3)
    v, t = quad(0.3)
    with render(scene, device, 4) as r:
        expected = r.film.mean()
    with render(with_object(scene, v, t, 0, DIFFUSE), device, 4) as r:
        image = r.film.mean()
    # The same samples: equal but for where the camera rays that pass the sheet go on from, a point offset off
    # it (offset.py), which moves each sample's point on the plane by a small fraction of a pixel (measured:
    # 5e-4 at most, relative); a shadow that stayed would be a difference of 100 %.
    assert np.allclose(image, expected, rtol=2e-3), np.abs(image / expected - 1).max()
    # The same sheet casting shadows: the plane in its shadow, black.
    with render(with_object(scene, v, t, 0, DIFFUSE | SHADOW), device, 4) as r:
        assert r.film.mean().max() == 0.0


def test_camera_rays_pass_what_the_camera_does_not_see(device):
    # The camera looks at the plane through a wall only shadow rays see, between it and the plane; the lights
    # are below the wall, so it casts no shadow either way.
    scene, _ = plane_under_point_lights(2)
    wall = np.array([[-20, -6, -1], [20, -6, -1], [20, -6, 10], [-20, -6, 10]], np.float32)
    t = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    with render(scene, device, 4) as r:
        expected = r.film.mean()
    with render(with_object(scene, wall, t, 0, SHADOW), device, 4) as r:
        image = r.film.mean()
    assert np.allclose(image, expected, rtol=2e-3), np.abs(image / expected - 1).max()  # as above
    with render(with_object(scene, wall, t, 0, SHADOW | CAMERA), device, 4) as r:
        assert r.film.mean().max() == 0.0  # seen: the wall, unlit from the camera's side


def test_diffuse_rays_pass_what_they_do_not_see(device):
    # A convex object under a uniform world reflects ρ Lw exactly; inside a black shell that only shadow rays
    # see (the world is not light-sampled: no shadow ray goes to it), it still does.
    v, t = uv_sphere(1.0, 16, 32)
    rho, lw = 0.6, 2.0
    scene = Scene(width=16, height=16, camera=look_at_camera((0, -3, 0), (0, 0, 0), fov_deg=25), vertices=v,
                  triangles=t, triangle_material=np.zeros(len(t)), material_albedo=[[rho] * 3, [0, 0, 0]],
                  material_emission=[[0, 0, 0], [0, 0, 0]], world_radiance=[lw] * 3)
    sv, st = uv_sphere(10.0, 8, 16, inward=True)
    with render(with_object(scene, sv, st, 1, SHADOW), device, 16, max_bounces=4) as r:
        centre = r.film.mean()[6:10, 6:10]
    assert np.allclose(centre, rho * lw, rtol=1e-5), centre.mean()
    with render(with_object(scene, sv, st, 1, SHADOW | DIFFUSE), device, 16, max_bounces=4) as r:
        assert r.film.mean()[6:10, 6:10].max() == 0.0


def test_a_holdout_is_a_transparent_black_hole(device):
    # A holdout square in front of a uniformly lit world: where the camera sees it, colour and alpha are 0;
    # elsewhere the world, alpha 1 (the film is not transparent: the holdout alone makes the alpha).
    scene = Scene(width=12, height=12, camera=look_at_camera((0, 0, 5), (0, 0, 0), up=(0, 1, 0), fov_deg=60),
                  vertices=np.zeros((0, 3)), triangles=np.zeros((0, 3)), triangle_material=np.zeros(0),
                  material_albedo=[[0.5] * 3], material_emission=[[1.0] * 3], world_radiance=[0.25, 0.5, 1.0])
    v, t = quad(0.0, half=1.0)
    scene = dataclasses.replace(scene, vertices=v, triangles=t, triangle_material=np.zeros(2, np.int32),
                                triangle_object=np.zeros(2, np.int32), object_names=["holdout"],
                                object_visibility=np.array([ALL_VISIBLE | HOLDOUT], np.int32))
    assert features_of(scene).holdout
    with render(scene, device, 8) as r:
        rgba = r.film.rgba()
    centre, corner = rgba[5:7, 5:7], rgba[0:2, 0:2]
    assert np.all(centre == 0.0)
    assert np.allclose(corner, [0.25, 0.5, 1.0, 1.0])


def test_instances_that_no_ray_sees_leave_the_scene_as_without_them(device):
    # Nine instanced spheres on a floor under a lamp (test_kernels_instances' scene), their object seen by no
    # kind of ray: the image of the floor and lamp alone, but for the restart offsets (as above).
    from tests.test_kernels_instances import spheres_scene

    scene = spheres_scene(instanced=True)
    without = dataclasses.replace(scene, instances=dataclasses.replace(
        scene.instances, instance_mesh=scene.instances.instance_mesh[:0],
        instance_transform=scene.instances.instance_transform[:0],
        instance_material_start=scene.instances.instance_material_start[:0],
        instance_object=scene.instances.instance_object[:0]))
    hidden = dataclasses.replace(
        scene, instances=dataclasses.replace(scene.instances, instance_object=np.ones(9, np.int32)),
        triangle_object=np.zeros(len(scene.triangles), np.int32), object_names=["floor and lamp", "spheres"],
        object_visibility=np.array([ALL_VISIBLE, 0], np.int32))
    assert features_of(hidden).visibility
    with render(without, device, 8, max_bounces=3) as r:
        expected = r.film.mean()
    with render(hidden, device, 8, max_bounces=3) as r:
        image = r.film.mean()
    assert np.allclose(image, expected, rtol=2e-3, atol=1e-6), np.abs(image - expected).max()
