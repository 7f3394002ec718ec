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

DEVICE_ITEMS = (
    ("AUTO", "Automatic", "The first CUDA GPU if there is one, otherwise all CPU cores"),
    ("CPU", "CPU", "All CPU cores"),
    ("CUDA", "CUDA", "The first CUDA GPU (falls back to the CPU, with a warning, when there is none)"),
    ("MULTI_CUDA", "All CUDA GPUs", "Every CUDA GPU (or those listed in GPUs), sharing each frame's samples"),
)


class WarptraceRenderSettings(bpy.types.PropertyGroup):
    samples: IntProperty(
        name="Samples", description="Samples per pixel to render", default=64, min=1, max=1 << 24,
        soft_max=4096)
    max_bounces: IntProperty(
        name="Max Bounces",
        description="Most diffuse reflections light may make on its way to the camera (1 is direct lighting "
                    "only; Cycles' Max Bounces B corresponds to B + 1 here). Russian roulette ends most paths "
                    "sooner without bias",
        default=12, min=0, max=1024, soft_max=64)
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


def register():
    bpy.utils.register_class(WarptraceRenderSettings)
    bpy.types.Scene.warptrace = PointerProperty(type=WarptraceRenderSettings, name="Warp Trace")


def unregister():
    del bpy.types.Scene.warptrace
    bpy.utils.unregister_class(WarptraceRenderSettings)
