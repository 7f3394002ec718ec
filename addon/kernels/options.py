"""Every tunable decision of the renderer, in one object passed down: :class:`RenderOptions`.

How meshes' BVHs are built and laid out on each kind of device, how CUDA launches the integrator, when lights
are split and when the light tree picks, and Russian roulette's rule. The defaults are the measured best
(docs/decisions.md gives each measurement and its command); experiments and benchmarks make other options with
``dataclasses.replace`` and hand them to the :class:`~addon.kernels.render.renderer.Renderer`. Nothing changes
the renderer's behaviour by patching module globals.

What changes the compiled integrator (the light choice, the BVH width, roulette, the CUDA launch) is part of the
kernel cache key (integrator/path.py), and what changes the trees (builders, leaf sizes) is part of the
Persistent Data geometry key (geometry/persistent.py), so two renders with different options never share
what they should not.

This module imports nothing of the renderer, so that every domain may import it.
"""

from __future__ import annotations

from dataclasses import dataclass


def is_cuda(device) -> bool:
    """Whether a Warp device name ("cpu", "cuda", "cuda:1") is a GPU."""
    return str(device).startswith("cuda")


@dataclass(frozen=True)
class BvhOptions:
    """How the meshes' BVHs are built and laid out on one kind of device (geometry/build.py)."""

    wide: bool
    """Trace meshes through BVH4s (geometry/bvh.py ``collapse``) rather than the binary trees they come from."""
    small_mesh_triangles: int = 100_000
    """Meshes of at most this many triangles are "small": they get ``small_mesh_builder`` and
    ``small_mesh_leaf_size``; larger ones the ``large_mesh_`` pair."""
    small_mesh_builder: str | None = None
    """Warp's builder for small meshes: "sah", "median", "lbvh", "cubql", or None for Warp's default (SAH on
    the CPU, LBVH on CUDA)."""
    large_mesh_builder: str | None = None
    small_mesh_leaf_size: int | None = None
    """Most triangles per leaf (None: Warp's default, 4)."""
    large_mesh_leaf_size: int | None = None
    own_sah_triangles: tuple[int, int] = (0, 0)
    """Meshes of more than the first and at most the second count of triangles get our own binned-SAH tree
    (geometry/sah.py) instead of Warp's (an empty range: never)."""
    own_sah_budget: int = 0
    """Triangles in all that one render's meshes may spend on our own SAH trees, which build slower than Warp's
    (docs/decisions.md; geometry/build.own_sah_choice: the flattened mesh first, then the instanced
    meshes, the most instanced first, each in ``own_sah_triangles``' range taking its turn while the total stays
    within this; the rest get Warp's tree). 0: no limit."""
    build_in_halves: bool = False
    """Large meshes are built as two halves at once on two threads and joined (where there are two cores)."""
    top_level_leaf_size: int = 1
    """Most instances per leaf of the wide top-level tree over the instances' bounds."""

    def builder(self, num_triangles: int) -> str | None:
        small = num_triangles <= self.small_mesh_triangles
        return self.small_mesh_builder if small else self.large_mesh_builder

    def leaf_size(self, num_triangles: int) -> int | None:
        small = num_triangles <= self.small_mesh_triangles
        return self.small_mesh_leaf_size if small else self.large_mesh_leaf_size

    def uses_own_sah(self, num_triangles: int) -> bool:
        return self.own_sah_triangles[0] < num_triangles <= self.own_sah_triangles[1]


CPU_BVH = BvhOptions(wide=True, small_mesh_builder="sah", large_mesh_builder="cubql", small_mesh_leaf_size=2,
                     own_sah_triangles=(1_000, 20_000), own_sah_budget=100_000, build_in_halves=True)
CUDA_BVH = BvhOptions(wide=False)


@dataclass(frozen=True)
class CudaLaunch:
    """How the integrator is launched on a GPU: ``threads`` per block, and ``min_blocks``, the blocks that
    must fit on one multiprocessor at once. ``min_blocks`` > 0 becomes CUDA's ``__launch_bounds__(threads,
    min_blocks)``, which caps the registers of a thread at 65536 / (threads x min_blocks) (spilling the rest to
    local memory); 0 leaves the register count to the compiler. Occupancy, not arithmetic, bounds a path
    tracer's speed on the GPU: each warp waits on memory in BVH traversal, and more resident warps hide it."""

    threads: int = 256
    min_blocks: int = 0

    @staticmethod
    def parse(text: str) -> "CudaLaunch":
        """``"256"`` (threads) or ``"128x5"`` (threads x min_blocks)."""
        threads, _, blocks = str(text).partition("x")
        return CudaLaunch(int(threads), int(blocks or 0))

    def __str__(self) -> str:
        return f"{self.threads}x{self.min_blocks}" if self.min_blocks else str(self.threads)

    @property
    def launch_bounds(self) -> tuple[int, int] | None:
        return (self.threads, self.min_blocks) if self.min_blocks else None


DEFAULT_CUDA_LAUNCH = CudaLaunch(128, 6)


@dataclass(frozen=True)
class LightOptions:
    """Which light next-event estimation samples at a vertex (lights/choice.py)."""

    split_max_lights: int = 8
    """Up to this many light objects, each shading point sends a shadow ray to every one of them ("light
    splitting", Cycles' former "Sample All Direct Lights") instead of picking one (0: never split)."""
    tree_min_entries: int = 5
    """From this many entries of the light distribution on, the light tree picks; below, power alone."""
    use_tree: bool = True
    """False: the light tree never picks (power alone, whatever the count)."""
    sample_environment: bool = True
    """Next-event estimation samples an environment image by its luminance (False: only cosine sampling finds
    it, as for a uniform world)."""


@dataclass(frozen=True)
class RouletteOptions:
    """Russian roulette (integrator/roulette.py): from which bounce, and with which survival probability."""

    start_bounce: int = 4
    """Paths are never ended by roulette before this many bounces are done."""
    sqrt_survival: bool = True
    """Survive with probability min(sqrt(m), 1) (True) or min(m, 1), m the throughput's largest component."""


@dataclass(frozen=True)
class InteractiveOptions:
    """How the viewport's interactive render spends its time (render/interactive.py): each redraw samples for
    what is left of ``frame_seconds`` once Blender's own drawing is done, so that Blender stays responsive and
    the image refines at a steady rate."""

    frame_seconds: float = 0.09
    """The period of a redraw: sampling, plus the time between updates (Blender drawing the image and the
    rest of its window, measured), about 11 updates a second (docs/benchmark-history.md)."""
    min_update_seconds: float = 0.015
    """Sampling time of an update however long Blender's drawing takes."""
    cpu_start_divider: int = 4
    """After a restart the first updates render 1/d of the region's width and height, d halving from this to
    1, one sample each, before the full frame accumulates: on the CPU, navigation shows an image at once."""
    cuda_start_divider: int = 1

    def start_divider(self, device) -> int:
        return max(1, self.cuda_start_divider if is_cuda(device) else self.cpu_start_divider)


@dataclass(frozen=True)
class RenderOptions:
    """Every tunable decision of a render (see the module's docstring)."""

    cpu_slice_pixels: int = 1 << 15
    """On the CPU a pass is cut into row slices of at most this many pixels (and at least four per thread):
    a stop is looked for between slices, so that Esc acts within one slice's time (about 0.05 s a sample on
    a 2-core VM) whatever the resolution. Slicing changes no pixel's value (each pixel's samples are added in
    order by one thread)."""

    portable_kernels: bool = True
    """On the CPU, where this machine's own (native) build of the integrator is not compiled yet and the package
    ships a portable build of it (kernels/portable.py), the render starts at once with the portable one while
    the native one compiles in a process of its own at the lowest priority (the two render about as fast:
    ``cpu_inline_threshold``), and switches to it between passes once it is ready. Off:
    the render waits for the native compile, as Warp alone would."""

    cpu_inline_threshold: int = 20000
    """LLVM's inlining threshold for both CPU builds of the integrator (0: LLVM's own, 225), which replaces Warp's
    default CPU flags (threshold 9000, SLP vectorization's depth capped at 4) for it. Warp passes structs by
    value, so each call that takes the scene's structs (the hit's position, a light's estimate, the traversal's
    node visit) copies kilobytes unless it is inlined. Measured (docs/decisions.md): the native build 1.04 to
    1.2 times as fast a sample as with Warp's defaults, the portable one as fast as the native (it was 1.7 to
    1.9 times slower with LLVM's 225), the same bits. Part of the kernels' names and cache keys; CUDA inlines
    everything anyway."""

    cpu_bvh: BvhOptions = CPU_BVH
    cuda_bvh: BvhOptions = CUDA_BVH
    cuda_launch: CudaLaunch = DEFAULT_CUDA_LAUNCH
    """The integrator's launch on a GPU (the CPU always builds one kernel, whatever this says)."""
    lights: LightOptions = LightOptions()
    roulette: RouletteOptions = RouletteOptions()
    interactive: InteractiveOptions = InteractiveOptions()
    """The viewport's updates (not the kernels': no part of any cache key)."""

    def bvh_for(self, device) -> BvhOptions:
        """The BVH options of ``device``'s kind."""
        return self.cuda_bvh if is_cuda(device) else self.cpu_bvh

    def launch_for(self, device) -> CudaLaunch:
        """The launch the integrator is built for on ``device`` (on the CPU, the default: no other is built)."""
        return self.cuda_launch if is_cuda(device) else DEFAULT_CUDA_LAUNCH


DEFAULT_OPTIONS = RenderOptions()
