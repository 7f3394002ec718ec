"""Panels: our own in Render Properties, and Blender's usual output, camera, light, material and world panels
made visible for this engine (they list the engines they serve in COMPAT_ENGINES)."""

from __future__ import annotations

import bpy

from . import compat

ENGINE_ID = "WARPTRACE"


class WarptracePanel:
    """A Render Properties panel that shows some of ``scene.warptrace``'s settings, Blender-style."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE_ID}
    PROPS: tuple[str, ...] = ()

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        col = layout.column()
        for prop in self.PROPS:
            col.prop(context.scene.warptrace, prop)


class RENDER_PT_warptrace_sampling(WarptracePanel, bpy.types.Panel):
    bl_label = "Sampling"
    PROPS = ("samples", "time_limit", "seed", "sampling_pattern")

    def draw(self, context):
        super().draw(context)
        # As Cycles draws it: a checkbox heading the threshold, the minimum below.
        settings = context.scene.warptrace
        col = self.layout.column()
        row = col.row(heading="Noise Threshold")
        row.prop(settings, "use_adaptive_sampling", text="")
        sub = row.row()
        sub.active = settings.use_adaptive_sampling
        sub.prop(settings, "noise_threshold", text="")
        sub = col.column()
        sub.active = settings.use_adaptive_sampling
        sub.prop(settings, "adaptive_min_samples")


class RENDER_PT_warptrace_sample_subset(WarptracePanel, bpy.types.Panel):
    """Cycles' Sampling > Advanced > Sample Subset: a checkbox in the header, offset and length below."""

    bl_label = "Sample Subset"
    bl_parent_id = "RENDER_PT_warptrace_sampling"
    bl_options = {"DEFAULT_CLOSED"}
    PROPS = ("sample_offset", "sample_subset_length")

    def draw_header(self, context):
        self.layout.prop(context.scene.warptrace, "use_sample_subset", text="")

    def draw(self, context):
        self.layout.active = context.scene.warptrace.use_sample_subset
        super().draw(context)


class RENDER_PT_warptrace_light_paths(WarptracePanel, bpy.types.Panel):
    bl_label = "Light Paths"
    PROPS = ("max_bounces",)


class RENDER_PT_warptrace_film(WarptracePanel, bpy.types.Panel):
    bl_label = "Film"
    PROPS = ("pixel_filter_type", "filter_width")

    def draw(self, context):
        super().draw(context)
        self.layout.prop(context.scene.render, "film_transparent", text="Transparent")


class RENDER_PT_warptrace_performance(WarptracePanel, bpy.types.Panel):
    bl_label = "Performance"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        pass  # as Cycles': the settings are in its sub-panels


class RENDER_PT_warptrace_performance_final_render(WarptracePanel, bpy.types.Panel):
    bl_label = "Final Render"
    bl_parent_id = "RENDER_PT_warptrace_performance"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        # Blender's own setting, where Cycles shows it: keep the BVHs between renders.
        layout.column().prop(context.scene.render, "use_persistent_data", text="Persistent Data")


def draw_device(self, context):
    """The Device setting under the Render Engine selector, where Cycles draws its own (appended to Blender's
    RENDER_PT_context while warptrace is registered)."""
    if context.engine != ENGINE_ID:
        return
    layout = self.layout
    layout.use_property_split = True
    layout.use_property_decorate = False
    col = layout.column()
    col.prop(context.scene.warptrace, "device")
    if context.scene.warptrace.device == "MULTI_CUDA":
        col.prop(context.scene.warptrace, "cuda_devices")


PANELS = (RENDER_PT_warptrace_sampling, RENDER_PT_warptrace_sample_subset, RENDER_PT_warptrace_light_paths,
          RENDER_PT_warptrace_film, RENDER_PT_warptrace_performance, RENDER_PT_warptrace_performance_final_render)
"""In Cycles' order: Sampling, Light Paths, Film, Performance."""

_made_compatible: list = []


def blender_panels_for_engine() -> list:
    """Blender's panels that serve BLENDER_RENDER, plus the material, light and world panels by name."""
    panels = [p for p in bpy.types.Panel.__subclasses__()
              if "BLENDER_RENDER" in getattr(p, "COMPAT_ENGINES", ()) and p.__name__ not in compat.EXCLUDED_PANELS]
    for name in compat.extra_panel_names():
        panel = getattr(bpy.types, name, None)
        if panel is not None and hasattr(panel, "COMPAT_ENGINES") and panel not in panels:
            panels.append(panel)
    return panels


def register():
    for panel in PANELS:
        bpy.utils.register_class(panel)
    bpy.types.RENDER_PT_context.append(draw_device)
    for panel in blender_panels_for_engine():
        if ENGINE_ID not in panel.COMPAT_ENGINES:
            panel.COMPAT_ENGINES.add(ENGINE_ID)
            _made_compatible.append(panel)


def unregister():
    bpy.types.RENDER_PT_context.remove(draw_device)
    while _made_compatible:
        _made_compatible.pop().COMPAT_ENGINES.discard(ENGINE_ID)
    for panel in reversed(PANELS):
        bpy.utils.unregister_class(panel)
