"""Panels: our own in Render Properties and for lights, laid out and named as Cycles' are, and Blender's usual
output, camera, material and world panels made visible for this engine (they list the engines they serve in
COMPAT_ENGINES)."""

from __future__ import annotations

import bpy

from . import compat

ENGINE_ID = "WARPTRACE"


class EnginePanel:
    """A Properties editor panel shown while warptrace is the render engine (``bl_context`` names the tab)."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def split_layout(self, decorate: bool = True):
        """The panel's layout with labels left of their values, as Cycles' panels draw settings (``decorate``:
        with the keyframe dots right of them, which Cycles leaves out of its passes and denoising panels)."""
        self.layout.use_property_split = True
        self.layout.use_property_decorate = decorate
        return self.layout


class SubPanelsOnly:
    """A panel that draws nothing of its own, as Cycles' Sampling, Light Paths, Film, Performance and Passes
    do: its settings are in its sub-panels."""

    def draw(self, context):
        pass


class WarptracePanel(EnginePanel):
    """A Render Properties panel that shows some of ``scene.warptrace``'s settings, Blender-style."""

    bl_context = "render"
    PROPS: tuple[str, ...] = ()

    def draw(self, context):
        col = self.split_layout().column()
        for prop in self.PROPS:
            col.prop(context.scene.warptrace, prop)


class RENDER_PT_warptrace_sampling(SubPanelsOnly, WarptracePanel, bpy.types.Panel):
    """Cycles' Sampling: a heading whose settings are in its sub-panels."""

    bl_label = "Sampling"


class RENDER_PT_warptrace_sampling_render(WarptracePanel, bpy.types.Panel):
    """Cycles' Sampling > Render: the noise threshold behind its checkbox; Max Samples and Min Samples while
    adaptive sampling is on, Samples while it is off (Cycles' labels); Time Limit."""

    bl_label = "Render"
    bl_parent_id = "RENDER_PT_warptrace_sampling"

    def draw(self, context):
        settings = context.scene.warptrace
        layout = self.split_layout()
        threshold = layout.column(align=True, heading="Noise Threshold").row(align=True)
        threshold.prop(settings, "use_adaptive_sampling", text="")
        value = threshold.row()
        value.active = settings.use_adaptive_sampling
        value.prop(settings, "noise_threshold", text="")
        col = layout.column(align=True)
        adaptive = settings.use_adaptive_sampling
        col.prop(settings, "samples", text="Max Samples" if adaptive else "Samples")
        if adaptive:
            col.prop(settings, "adaptive_min_samples", text="Min Samples")
        col.prop(settings, "time_limit")


class RENDER_PT_warptrace_sampling_advanced(WarptracePanel, bpy.types.Panel):
    """Cycles' Sampling > Advanced: the random numbers' pattern and seed."""

    bl_label = "Advanced"
    bl_parent_id = "RENDER_PT_warptrace_sampling"
    bl_options = {"DEFAULT_CLOSED"}
    PROPS = ("sampling_pattern", "seed")


class RENDER_PT_warptrace_sampling_advanced_sample_subset(WarptracePanel, bpy.types.Panel):
    """Cycles' Sampling > Advanced > Sample Subset: a checkbox in the header, offset and length below."""

    bl_label = "Sample Subset"
    bl_parent_id = "RENDER_PT_warptrace_sampling_advanced"
    bl_options = {"DEFAULT_CLOSED"}
    PROPS = ("sample_offset", "sample_subset_length")

    def draw_header(self, context):
        self.layout.prop(context.scene.warptrace, "use_sample_subset", text="")

    def draw(self, context):
        self.layout.active = context.scene.warptrace.use_sample_subset
        super().draw(context)


class RENDER_PT_warptrace_light_paths(SubPanelsOnly, WarptracePanel, bpy.types.Panel):
    """Cycles' Light Paths: a heading whose settings are in its sub-panels. Of Cycles' sub-panels only Max
    Bounces is here: warptrace does not clamp, has no caustics (no glossy or refractive surface) and no fast GI
    approximation."""

    bl_label = "Light Paths"
    bl_options = {"DEFAULT_CLOSED"}


class RENDER_PT_warptrace_light_paths_max_bounces(WarptracePanel, bpy.types.Panel):
    """Cycles' Light Paths > Max Bounces: Total and Diffuse. Cycles' Glossy, Transmission, Volume and
    Transparent limits are left out: warptrace has no such surfaces, so they would change nothing."""

    bl_label = "Max Bounces"
    bl_parent_id = "RENDER_PT_warptrace_light_paths"

    def draw(self, context):
        settings = context.scene.warptrace
        layout = self.split_layout()
        layout.column(align=True).prop(settings, "max_bounces", text="Total")
        layout.column(align=True).prop(settings, "diffuse_bounces", text="Diffuse")


class RENDER_PT_warptrace_film(SubPanelsOnly, WarptracePanel, bpy.types.Panel):
    """Cycles' Film: its own setting, Exposure, is not warptrace's (Color Management's Exposure applies)."""

    bl_label = "Film"
    bl_options = {"DEFAULT_CLOSED"}


class RENDER_PT_warptrace_film_pixel_filter(WarptracePanel, bpy.types.Panel):
    """Cycles' Film > Pixel Filter. Width stays shown for Box, whose width warptrace honours (Cycles renders
    every box 1 px wide and hides it)."""

    bl_label = "Pixel Filter"
    bl_parent_id = "RENDER_PT_warptrace_film"

    def draw(self, context):
        settings = context.scene.warptrace
        col = self.split_layout().column()
        col.prop(settings, "pixel_filter_type", text="Type")
        col.prop(settings, "filter_width")


class RENDER_PT_warptrace_film_transparency(SubPanelsOnly, WarptracePanel, bpy.types.Panel):
    """Cycles' Film > Transparent: Blender's own Transparent setting in the header. Cycles' Transparent Glass
    is left out (no glass)."""

    bl_label = "Transparent"
    bl_parent_id = "RENDER_PT_warptrace_film"

    def draw_header(self, context):
        self.layout.prop(context.scene.render, "film_transparent", text="")


class RENDER_PT_warptrace_performance(SubPanelsOnly, WarptracePanel, bpy.types.Panel):
    bl_label = "Performance"
    bl_options = {"DEFAULT_CLOSED"}


class RENDER_PT_warptrace_performance_final_render(WarptracePanel, bpy.types.Panel):
    bl_label = "Final Render"
    bl_parent_id = "RENDER_PT_warptrace_performance"

    def draw(self, context):
        # Blender's own setting, where Cycles shows it: keep the BVHs between renders.
        self.split_layout().column().prop(context.scene.render, "use_persistent_data", text="Persistent Data")


class WarptraceLightPanel(EnginePanel):
    """A light's Object Data panel. Blender's own light panels are left to EEVEE (compat.EXCLUDED_PANELS):
    in Blender 3.4 they show EEVEE's Diffuse, Specular and Volume factors, and in every version a second Light
    panel with only the type; these draw, as Cycles' do, what warptrace renders."""

    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return context.light is not None and super().poll(context)


class DATA_PT_warptrace_light(WarptraceLightPanel, bpy.types.Panel):
    """Cycles' Light panel: type, colour (or temperature and tint), power, and the size of each type of light.
    Settings that a Blender version lacks (temperature, exposure, Normalize, Soft Falloff came in 4.x) are
    not drawn there."""

    bl_label = "Light"

    def draw(self, context):
        light = context.light
        layout = self.layout
        layout.row().prop(light, "type", expand=True)
        layout.use_property_split = True
        col = layout.column()
        temperature = getattr(light, "use_temperature", None)
        if temperature is not None:
            row = col.column(align=True, heading="Temperature").row(align=True)
            row.prop(light, "use_temperature", text="")
            value = row.row()
            value.active = temperature
            value.prop(light, "temperature", text="")
        col.prop(light, "color", text="Tint" if temperature else "Color")
        layout.separator()
        col = layout.column()
        for name in ("energy", "exposure", "normalize"):
            if hasattr(light, name):
                col.prop(light, name)
        layout.separator()
        col = layout.column()
        if light.type in {"POINT", "SPOT"}:
            col.prop(light, "shadow_soft_size", text="Radius")
            if hasattr(light, "use_soft_falloff"):
                col.prop(light, "use_soft_falloff")
        elif light.type == "SUN":
            col.prop(light, "angle")
        elif light.type == "AREA":
            col.prop(light, "shape")
            sizes = col.column(align=True)
            if light.shape in {"RECTANGLE", "ELLIPSE"}:
                sizes.prop(light, "size", text="Size X")
                sizes.prop(light, "size_y", text="Y")
            else:
                sizes.prop(light, "size")


class DATA_PT_warptrace_light_settings(WarptraceLightPanel, bpy.types.Panel):
    """Cycles' light Settings, those warptrace honours: Multiple Importance and Portal (the light's Cycles
    settings, there while the Cycles add-on is enabled). Cycles' Max Bounces, Cast Shadow and Shadow Caustics
    per light are left out: warptrace has none of them."""

    bl_label = "Settings"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return super().poll(context) and getattr(context.light, "cycles", None) is not None

    def draw(self, context):
        light = context.light
        col = self.split_layout().column()
        mis = col.column()
        mis.active = not (light.type == "AREA" and light.cycles.is_portal)
        mis.prop(light.cycles, "use_multiple_importance_sampling", text="Multiple Importance")
        if light.type == "AREA":
            col.prop(light.cycles, "is_portal", text="Portal")


class DATA_PT_warptrace_light_beam_shape(WarptraceLightPanel, bpy.types.Panel):
    """Cycles' Beam Shape of a spot light: angle and blend (and Blender's cone display). An area light's
    Spread, which Cycles also shows here, is left out: warptrace does not model it (and says so)."""

    bl_label = "Beam Shape"
    bl_parent_id = "DATA_PT_warptrace_light"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.light.type == "SPOT"

    def draw(self, context):
        light = context.light
        col = self.split_layout().column()
        col.prop(light, "spot_size", text="Angle")
        col.prop(light, "spot_blend", text="Blend", slider=True)
        col.prop(light, "show_cone")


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


class ViewLayerPanel(EnginePanel):
    """A View Layer Properties panel (the passes, engine/passes.py)."""

    bl_context = "view_layer"


class RENDER_PT_warptrace_passes(SubPanelsOnly, ViewLayerPanel, bpy.types.Panel):
    bl_label = "Passes"


class RENDER_PT_warptrace_passes_data(ViewLayerPanel, bpy.types.Panel):
    bl_label = "Data"
    bl_parent_id = "RENDER_PT_warptrace_passes"

    def draw(self, context):
        layout = self.split_layout(decorate=False)
        view_layer = context.view_layer
        ours = view_layer.warptrace
        col = layout.column(heading="Include", align=True)
        col.prop(view_layer, "use_pass_combined")
        col.prop(view_layer, "use_pass_z")
        col.prop(view_layer, "use_pass_position")
        col.prop(view_layer, "use_pass_normal")
        col.prop(ours, "denoising_store_passes", text="Denoising Data")
        col = layout.column(heading="Debug", align=True)
        col.prop(ours, "pass_debug_sample_count", text="Sample Count")
        col.prop(ours, "pass_noise", text="Noise")


class RENDER_PT_warptrace_passes_light(ViewLayerPanel, bpy.types.Panel):
    bl_label = "Light"
    bl_parent_id = "RENDER_PT_warptrace_passes"

    def draw(self, context):
        layout = self.split_layout(decorate=False)
        col = layout.column(heading="Other", align=True)
        col.prop(context.view_layer, "use_pass_emit", text="Emission")


class RENDER_PT_warptrace_sampling_render_denoise(WarptracePanel, bpy.types.Panel):
    """Cycles' Sampling > Render > Denoise: a checkbox in the header, the inputs and prefilter below
    (engine/denoising.py)."""

    bl_label = "Denoise"
    bl_parent_id = "RENDER_PT_warptrace_sampling_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.warptrace, "use_denoising", text="")

    def draw(self, context):
        settings = context.scene.warptrace
        layout = self.split_layout(decorate=False)
        col = layout.column()
        col.active = settings.use_denoising
        col.label(text="OpenImageDenoise")
        col.prop(settings, "denoising_input_passes", text="Passes")
        col.prop(settings, "denoising_prefilter", text="Prefilter")
        layout.prop(settings, "use_preview_denoising")


PANELS = (RENDER_PT_warptrace_sampling, RENDER_PT_warptrace_sampling_render,
          RENDER_PT_warptrace_sampling_render_denoise, RENDER_PT_warptrace_sampling_advanced,
          RENDER_PT_warptrace_sampling_advanced_sample_subset, RENDER_PT_warptrace_light_paths,
          RENDER_PT_warptrace_light_paths_max_bounces, RENDER_PT_warptrace_film, RENDER_PT_warptrace_film_pixel_filter,
          RENDER_PT_warptrace_film_transparency, RENDER_PT_warptrace_performance,
          RENDER_PT_warptrace_performance_final_render, RENDER_PT_warptrace_passes, RENDER_PT_warptrace_passes_data,
          RENDER_PT_warptrace_passes_light, DATA_PT_warptrace_light, DATA_PT_warptrace_light_settings,
          DATA_PT_warptrace_light_beam_shape)
"""In Cycles' order (the order Blender draws them in): Sampling, Light Paths, Film, Performance, each with the
sub-panels of Cycles' that warptrace has a setting for, named as Cycles' are; then the view layer's Passes (in
the View Layer tab, named RENDER_PT as Cycles' are) and the light's panels."""

_made_compatible: list = []


def blender_panels_for_engine() -> list:
    """Blender's panels that serve BLENDER_RENDER, plus the material and world panels by name. An excluded
    panel's copies (5.x draws some in the node editor's sidebar too, as NODE_<name>, sharing the original's
    COMPAT_ENGINES set) are excluded with it."""
    excluded_sets = [getattr(bpy.types, name).COMPAT_ENGINES for name in compat.EXCLUDED_PANELS
                     if hasattr(getattr(bpy.types, name, None), "COMPAT_ENGINES")]
    panels = [p for p in bpy.types.Panel.__subclasses__()
              if "BLENDER_RENDER" in getattr(p, "COMPAT_ENGINES", ()) and p.__name__ not in compat.EXCLUDED_PANELS
              and not any(p.COMPAT_ENGINES is s for s in excluded_sets)]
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
