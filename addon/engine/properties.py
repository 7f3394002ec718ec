"""Render settings, ``scene.warptrace``: a PropertyGroup that attaches itself in ``register``."""


import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

FILTER_ITEMS = (
    ("BLACKMAN_HARRIS", "Blackman-Harris", "Cycles' default pixel filter"),
    ("BOX", "Box", "Each sample counts in its pixel only"),
)

PATTERN_ITEMS = (
    ("SOBOL_BURLEY", "Sobol-Burley", "Owen-scrambled Sobol sequence: stratified samples, less noise for the "
     "same count (Cycles' default)"),
    ("RANDOM", "Random", "Independent random numbers"),
)

DENOISING_INPUT_ITEMS = (
    ("RGB", "None", "The image alone"),
    ("RGB_ALBEDO", "Albedo", "The image, guided by the first surfaces' albedo"),
    ("RGB_ALBEDO_NORMAL", "Albedo and Normal", "The image, guided by the first surfaces' albedo and normal"),
)
"""Cycles' denoising_input_passes."""

DENOISING_PREFILTER_ITEMS = (
    ("NONE", "None", "The albedo and normal are taken as free of noise"),
    ("FAST", "Fast", "The albedo and normal may be noisy: the denoiser allows for it, at little extra time"),
    ("ACCURATE", "Accurate", "The albedo and normal are denoised first, then guide the image's denoising "
     "(best quality, more time)"),
)
"""Cycles' denoising_prefilter."""

DEVICE_ITEMS = (
    ("AUTO", "Automatic", "The first CUDA GPU if there is one, otherwise all CPU cores"),
    ("CPU", "CPU", "All CPU cores"),
    ("CUDA", "CUDA", "The first CUDA GPU (falls back to the CPU, with a warning, when there is none)"),
    ("MULTI_CUDA", "All CUDA GPUs", "Every CUDA GPU (or those listed in GPUs), sharing each frame's samples"),
)


MAX_BOUNCES = 1024
"""The largest Max Bounces and Diffuse Bounces, Cycles' own bound."""

SETTINGS_VERSION = 1
"""What the settings mean, stored with each scene. 0 (files saved before the number existed): Max Bounces N was
the number of diffuse reflections, Cycles' N - 1, with no Diffuse Bounces. 1: Max Bounces and Diffuse Bounces as
in Cycles."""


def effective_bounces(settings) -> int:
    """The most bounces a path makes, in Cycles' count (0: direct light only): Cycles ends a path at its total
    limit or at the limit of the bounce's kind, and every warptrace surface reflects diffusely, so the smaller of
    Max Bounces and Diffuse Bounces."""
    return min(settings.max_bounces, settings.diffuse_bounces)


def kernel_bounces(settings) -> int:
    """The kernels' ``max_bounces`` for these settings. The kernel counts diffuse reflections on the way to the
    camera (addon/kernels/integrator/path.py), so direct light is 1 there and Cycles' count is one fewer; this is
    the one place that maps one to the other."""
    return effective_bounces(settings) + 1


class WarptraceRenderSettings(bpy.types.PropertyGroup):
    samples: IntProperty(
        name="Samples", description="Samples per pixel to render", default=64, min=1, max=1 << 24,
        soft_max=4096)
    # Light Paths > Max Bounces, as Cycles' (names, meanings, limits, defaults): 0 is direct light only.
    max_bounces: IntProperty(
        name="Max Bounces",
        description="Most bounces of any kind a path may make (0: direct light only, as in Cycles); Russian "
                    "roulette ends most paths sooner without bias",
        default=12, min=0, max=MAX_BOUNCES)
    diffuse_bounces: IntProperty(
        name="Diffuse Bounces",
        description="Most diffuse bounces a path may make, within the total above (0: direct light only, as in "
                    "Cycles). Every warptrace surface is diffuse, so the smaller of the two is the limit",
        default=4, min=0, max=MAX_BOUNCES)
    settings_version: IntProperty(
        name="Settings Version", description="Meaning of these settings when the file was saved "
        "(addon/engine/versioning.py brings older files up to date)", default=SETTINGS_VERSION, min=0,
        options={"HIDDEN"})
    time_limit: FloatProperty(
        name="Time Limit", description="Stop after this many seconds, whatever the sample count (0: no limit)",
        default=0.0, min=0.0, soft_max=3600.0, subtype="TIME_ABSOLUTE", unit="TIME_ABSOLUTE")
    use_adaptive_sampling: BoolProperty(
        name="Noise Threshold", description="Stop sampling pixels once their noise is below the threshold; with a "
        "time limit, also spend the time on the pixels where a sample lowers the error most", default=True)
    noise_threshold: FloatProperty(
        name="Noise Threshold", description="Relative noise (standard error over brightness, brightness floored "
        "at 0.1) below which a pixel stops sampling", default=0.01, min=0.0001, max=1.0, soft_min=0.001,
        precision=4)
    adaptive_min_samples: IntProperty(
        name="Min Samples", description="Samples every pixel takes before adaptive sampling may stop it "
        "(0: automatic, 32)", default=0, min=0, soft_max=4096)
    use_sample_subset: BoolProperty(
        name="Sample Subset", description="Render only the samples from Offset to Offset + Length of the Samples "
        "above (as Cycles' Sample Subset): machines of a render farm render disjoint subsets of one frame with the "
        "same seed, and tools/merge_chunks.py adds them into the image one machine would make", default=False)
    sample_offset: IntProperty(name="Offset", description="0-based index of the first sample to render",
                               default=0, min=0, max=1 << 24)
    sample_subset_length: IntProperty(name="Length", description="Number of samples in this subset",
                                      default=2048, min=1, max=1 << 24)
    seed: IntProperty(name="Seed", description="Seed of the random numbers; a seed and device give the same "
                      "image every time", default=0, min=0)
    sampling_pattern: EnumProperty(name="Pattern", description="Random number pattern for sampling",
                                   items=PATTERN_ITEMS, default="SOBOL_BURLEY")
    device: EnumProperty(name="Device", description="Where the path tracer runs", items=DEVICE_ITEMS,
                         default="AUTO")
    cuda_devices: StringProperty(name="GPUs", description="CUDA device numbers that take part when Device is "
                                 "All CUDA GPUs, comma-separated (empty: all)", default="")
    pixel_filter_type: EnumProperty(name="Pixel Filter", description="Shape of the pixel filter, as in Cycles",
                                    items=FILTER_ITEMS, default="BLACKMAN_HARRIS")
    filter_width: FloatProperty(name="Width", description="Pixel filter width in pixels", default=1.5,
                                min=0.01, max=10.0, subtype="PIXEL")
    # Sampling > Denoise, as Cycles' (engine/denoising.py). Off by default, unlike Cycles' final render: the
    # unbiased image is what warptrace's accuracy figures measure, and a denoiser trades noise for bias.
    use_denoising: BoolProperty(
        name="Denoise", description="Denoise the rendered image with OpenImageDenoise (the noisy one is kept in "
        "the Noisy Image pass)", default=False)
    denoising_input_passes: EnumProperty(
        name="Passes", description="Passes used by the denoiser to distinguish noise from shader and geometry "
        "detail", items=DENOISING_INPUT_ITEMS, default="RGB_ALBEDO_NORMAL")
    denoising_prefilter: EnumProperty(
        name="Prefilter", description="Prefilter the input images for denoising", items=DENOISING_PREFILTER_ITEMS,
        default="ACCURATE")
    use_preview_denoising: BoolProperty(
        name="Viewport Denoise", description="Denoise the Rendered viewport's image (with the Passes above and the "
        "Fast prefilter, as Cycles' viewport denoises by default), about twice a second while it refines",
        default=False)


class WarptraceViewLayerSettings(bpy.types.PropertyGroup):
    """``view_layer.warptrace``: the passes Blender's ViewLayer has no flag for (Cycles keeps the same ones in
    ``view_layer.cycles``)."""

    denoising_store_passes: BoolProperty(
        name="Denoising Data", description="Store the denoising feature passes (Denoising Albedo, Normal and "
        "Depth), for the compositor's Denoise node", default=False)
    pass_debug_sample_count: BoolProperty(
        name="Sample Count", description="Number of samples each pixel took (with adaptive sampling, fewer where "
        "it converged sooner)", default=False)
    pass_noise: BoolProperty(
        name="Noise", description="Each pixel's noise: the standard error of its estimate per channel, from the "
        "variance of its samples", default=False)


SETTINGS = ((bpy.types.Scene, WarptraceRenderSettings), (bpy.types.ViewLayer, WarptraceViewLayerSettings))
"""Each property group and the Blender type it attaches to as ``.warptrace``."""


def register():
    for owner, group in SETTINGS:
        bpy.utils.register_class(group)
        owner.warptrace = PointerProperty(type=group, name="Warp Trace")


def unregister():
    for owner, group in reversed(SETTINGS):
        del owner.warptrace
        bpy.utils.unregister_class(group)
