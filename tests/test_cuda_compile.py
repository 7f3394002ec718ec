"""The integrator's CUDA code compiles, on machines without a GPU too: Warp's NVRTC builds a cubin for sm_90
(H100/H200) with no driver, so a kernel change that breaks only the CUDA build fails here, not first on the
device. The launch bounds reach the compiler: the register count fits the resident warps they promise."""

from __future__ import annotations

import pytest

from addon.kernels.integrator.features import Features
from addon.kernels.options import DEFAULT_CUDA_LAUNCH, CudaLaunch
from addon.kernels.runtime import init_warp
from support.cuda_cubin import kernel_resources, resident_warps

# Kernels that between them switch on every feature (depth of field and orthographic exclude each other; the
# wide BVH, the CPU's, is compiled for CUDA too, with and without instances, so that it can be measured there;
# issue 21's ray visibility, holdouts and data passes together with points and a transparent film).
FEATURE_SETS = {
    "lens_instances_power": Features(dof=True, transparent=True, smooth_normals=True, light_objects=True,
                                     hittable_lights=True, suns=True, instances=True),
    "ortho_tree_split_random": Features(ortho=True, light_objects=True, hittable_lights=True, tree_lights=True,
                                        split_lights=True, random_pattern=True, wide_bvh=True),
    "instances_wide": Features(smooth_normals=True, light_objects=True, hittable_lights=True, instances=True,
                               wide_bvh=True),
    "textures_environment_points": Features(smooth_normals=True, light_objects=True, instances=True, textures=True,
                                            points=True, environment=True, environment_nee=True),
    "passes_visibility_holdout": Features(smooth_normals=True, light_objects=True, hittable_lights=True,
                                          instances=True, split_lights=True, visibility=True, holdout=True,
                                          data_passes=True, points=True, transparent=True),
}


@pytest.mark.parametrize("name", sorted(FEATURE_SETS))
def test_cuda_kernel_compiles_and_fits_its_launch(name):
    init_warp()
    capped = CudaLaunch(DEFAULT_CUDA_LAUNCH.threads, max(DEFAULT_CUDA_LAUNCH.min_blocks, 2))
    for launch in (DEFAULT_CUDA_LAUNCH, capped):
        r = kernel_resources(FEATURE_SETS[name], launch)
        print(f"MEASURED {name} launch {launch}: {r['registers']} registers, frame {r['frame_bytes']} bytes, "
              f"{r['warps_per_sm']} warps per multiprocessor")
        assert 0 < r["registers"] <= 255
        if launch.min_blocks:
            assert r["warps_per_sm"] >= launch.min_blocks * launch.threads // 32, r
    assert resident_warps(128, 256) == 16 and resident_warps(161, 256) == 8 and resident_warps(161, 128) == 12
