"""The Rendered viewport: a 3D view in Rendered shading, path traced progressively and drawn through Blender's
colour management.

Blender calls ``view_update`` once at the start and whenever the scene changed, and ``view_draw`` on every
redraw of the region, both on its main thread. view_update (or a redraw that finds the render settings changed:
setting them from Python updates no depsgraph) exports the scene and hands it to a worker thread, which starts
Warp, compiles the kernels (seconds, the first time; the viewport says "Loading kernels" meanwhile and stays
responsive), uploads the scene and builds its BVHs: the meshes and BVHs are kept
(GeometryCache) while the geometry is the same, so an edit of a material, light or the world re-uploads only
those. view_draw reads the view's camera from the region, restarts the render where it moved or the region was
resized (Renderer.set_view: nothing is uploaded again), takes one update of samples (kernels/render/
interactive.py: coarse first on the CPU, then as much as fits InteractiveOptions.frame_seconds less Blender's
drawing), draws the image as a float texture, and asks for the next redraw until the render has the scene's
Samples. Export and drawing run on Blender's main thread, which also samples, in these short updates; the
worker never touches bpy.
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout

import bpy
import numpy as np

from ..kernels import describe_device
from ..kernels.geometry.persistent import GeometryCache
from ..kernels.integrator.features import features_of
from ..kernels.integrator.path import load_kernels
from ..kernels.render.devices import resolve_devices
from ..kernels.render.interactive import InteractiveRender
from ..kernels.render.renderer import create_renderer
from ..kernels.runtime import init_warp
from ..kernels.scene import Camera
from . import compat
from .denoising import DenoiseError, denoise_combined
from .errors import ErrorLog
from .final_render import kernel_build_note
from .export import export_scene
from .export.camera import region_camera
from .properties import kernel_bounces

WAIT_FOR_WORKER = 0.05
"""Seconds a redraw waits for the worker before it draws what it has: a scene whose kernels are compiled and
whose BVHs are kept is ready within it, so an edit restarts the image in the same frame."""

DENOISE_INTERVAL = 0.5
"""Seconds between two denoisings of the viewport while it refines (OIDN takes a good part of that on a
2-core CPU)."""

last_view: dict = {}
"""The last viewport update in this Blender session (for scripts, tests and benchmarks/viewport_rate.py):
draws, samples, updates (since the last restart, and in all), restarts and when the last was (perf_counter), the frame
and region sizes, the divider and row sets, seconds of the last update and of all, the device, whether the
meshes and BVHs were kept from the renderer before."""


def view_update(engine, context, depsgraph) -> None:
    try:
        session(engine).sync(context, depsgraph)
    except Exception as e:  # never take Blender down: say what went wrong where the image would be
        traceback.print_exc()
        session(engine).error = f"Warp Trace | viewport failed: {type(e).__name__}: {e}"


def view_draw(engine, context, depsgraph) -> None:
    view = session(engine)
    try:
        view.draw(engine, context, depsgraph)
    except Exception as e:
        traceback.print_exc()
        view.error = f"Warp Trace | viewport failed: {type(e).__name__}: {e}"
        engine.update_stats("", view.error)


def session(engine) -> "ViewportSession":
    """The engine's viewport session, made on first use (Blender makes one engine per 3D view)."""
    found = getattr(engine, "warptrace_viewport", None)
    if found is None:
        found = engine.warptrace_viewport = ViewportSession()
    return found


def free(engine) -> None:
    """Stop the engine's viewport session, if it has one (Blender frees the engine when the view leaves Rendered
    shading)."""
    try:
        found = getattr(engine, "warptrace_viewport", None)
    except ReferenceError:  # Blender's side of the engine is gone already: so is the session's owner
        return
    if found is not None:
        found.close()
        engine.warptrace_viewport = None


def settings_key(scene) -> tuple:
    """What of the scene itself the image depends on: warptrace's settings, the film's transparency, the world
    and the camera. Compared at every redraw: setting them from Python updates no depsgraph (nor, so,
    view_update)."""
    settings = scene.warptrace
    values = tuple(getattr(settings, p.identifier) for p in settings.bl_rna.properties if p.identifier != "rna_type")
    world = scene.world.name_full if scene.world is not None else None
    camera = scene.camera.name_full if scene.camera is not None else None
    return values, bool(scene.render.film_transparent), world, camera


def objects_key(depsgraph) -> tuple:
    """Which objects the view shows (hiding one updates only the scene)."""
    return tuple(sorted(ob.name_full for ob in depsgraph.objects))


def data_changed(depsgraph) -> bool:
    """Whether ``depsgraph``'s updates change what it renders: an update of any datablock other than the scene
    (whose own settings :func:`settings_key` compares) or a camera, an object's only with its geometry,
    transform or shading (a selection updates the scene only; a material's edit its objects' shading)."""
    for update in depsgraph.updates:
        data = update.id
        if isinstance(data, (bpy.types.Scene, bpy.types.Camera)) or \
                isinstance(data, bpy.types.Object) and data.type == "CAMERA":
            continue  # cameras reach the image through the region's matrices, read at each redraw
        if isinstance(data, bpy.types.Object) and not (
                update.is_updated_geometry or update.is_updated_transform or update.is_updated_shading):
            continue
        return True
    return False


def view_key(camera: Camera, width: int, height: int) -> tuple:
    """What a restart is for: the camera's every field and the region's size."""
    fields = dataclasses.asdict(camera)
    fields["to_world"] = np.asarray(camera.to_world, np.float64).tobytes()
    return tuple(sorted(fields.items())), int(width), int(height)


@dataclasses.dataclass
class RenderParams:
    """What a viewport renderer is made with, from the scene's settings."""

    device: str
    """The Device setting ('AUTO', 'CPU', ...), resolved by the worker."""
    cuda_devices: str
    max_bounces: int
    seed: int
    pattern: str
    samples: int
    kernel_cache: str | None
    """Where Warp keeps the compiled kernels (compat.kernel_cache_dir, which only the main thread may ask)."""
    denoise: bool = False
    """Viewport Denoise: the renderer records the data passes the denoiser needs."""


class ViewportSession:
    """The Rendered viewport of one 3D view: the exported scene, the worker that prepares its renderer, the
    interactive render, and the texture it is drawn from."""

    def __init__(self):
        self._worker = ThreadPoolExecutor(1, thread_name_prefix="warptrace-viewport")
        self._pending: Future | None = None
        self._stale: list[Future] = []
        self.cache = GeometryCache()
        self.scene = None
        """The exported scene (kernels.Scene) the latest renderer was asked for."""
        self.params: RenderParams | None = None
        self.signature = None
        self.interactive: InteractiveRender | None = None
        self.view = None
        self.stage = ""
        """What the worker does now, for the viewport's text."""
        self.error: str | None = None
        self.warnings: list[str] = []
        self.device_name = ""
        self.display = TextureDisplay()
        self.updates = 0
        self.restarts = 0
        self.restarted_at = 0.0
        self.sampling_seconds = 0.0
        self._denoised = None
        self._denoised_at: float | None = None

    # Blender's main thread.

    def sync(self, context, depsgraph, force: bool = False) -> None:
        """Export the scene if it is new or changed (or ``force``), and have the worker prepare its renderer."""
        signature = settings_key(depsgraph.scene_eval), objects_key(depsgraph)
        if not force and self.scene is not None and signature == self.signature and not data_changed(depsgraph):
            return
        self.signature = signature
        log = ErrorLog()
        camera = region_camera(context.region_data, depsgraph, log)
        if self.scene is not None:
            # Positions are exported relative to the camera; keeping the first export's origin keeps the same
            # geometry's arrays the same, bit for bit, so that its BVHs are found in the cache again.
            camera.to_world[:3, 3] = self.scene.origin
        scene = export_scene(depsgraph, log, camera=camera)
        scene.width, scene.height = max(1, context.region.width), max(1, context.region.height)
        scene.film = dataclasses.replace(scene.film, region_x=0, region_y=0, region_width=0, region_height=0)
        settings = depsgraph.scene_eval.warptrace
        self.params = RenderParams(settings.device, settings.cuda_devices, kernel_bounces(settings), settings.seed,
                                   settings.sampling_pattern, settings.samples, compat.kernel_cache_dir(),
                                   settings.use_preview_denoising)
        self.warnings = log.messages
        self._prepare(scene)

    def draw(self, engine, context, depsgraph) -> None:
        """One redraw: take the worker's renderer when it is ready, restart where the view changed, one update
        of samples, draw."""
        width, height = context.region.width, context.region.height
        last_view["draws"] = last_view.get("draws", 0) + 1
        scene = depsgraph.scene_eval
        if self.signature is not None and settings_key(scene) != self.signature[0]:
            self.sync(context, depsgraph, force=True)
        self._poll(WAIT_FOR_WORKER)
        if self.error:
            engine.update_stats("", self.error)
            last_view["error"] = self.error
            return
        interactive = self.interactive
        if self._pending is not None or interactive is None:
            engine.update_stats("", " | ".join(t for t in ("Warp Trace", self.stage, self.device_name) if t))
            last_view["stage"] = self.stage
            self.display.draw(engine, scene, width, height)
            engine.tag_redraw()
            return
        camera = region_camera(context.region_data, depsgraph, ErrorLog())
        camera.to_world[:3, 3] -= interactive.renderer.scene.origin
        key = view_key(camera, width, height)
        if key != self.view:
            if not interactive.restart(camera, width, height):
                # The view needs another kernel (perspective to orthographic, say): a renderer for it.
                self._prepare(dataclasses.replace(self.scene, camera=camera))
                engine.tag_redraw()
                return
            self.view = key
            self.restarts += 1
            self.restarted_at = time.perf_counter()
        seconds = 0.0
        if not interactive.done:
            seconds = interactive.update()
            self.updates += 1
            self.sampling_seconds += seconds
            self.display.upload(self.denoised(interactive, scene.warptrace))
        self.display.draw(engine, scene, width, height)
        if not interactive.done:
            engine.tag_redraw()
        engine.update_stats("", self.stats_line())
        last_view.update(samples=interactive.full_samples, max_samples=interactive.max_samples,
                         updates=interactive.updates, updates_total=self.updates, restarts=self.restarts,
                         restarted_at=self.restarted_at, frame=interactive.frame_size, region=(width, height),
                         divider=interactive.divider, row_sets=interactive.row_sets, update_seconds=seconds,
                         sampling_seconds_total=self.sampling_seconds, device=self.device_name,
                         done=interactive.done, reused_geometry=interactive.renderer.reused_geometry,
                         stage="Sampling", error=None)

    def denoised(self, interactive: InteractiveRender, settings) -> np.ndarray:
        """The image to show: with Viewport Denoise, once every pixel of the full frame has a sample, the
        denoised film at most every DENOISE_INTERVAL seconds (and at the last sample), the last denoised image
        in between; the film as it is otherwise."""
        image = interactive.image()
        if not self.params.denoise or interactive.divider > 1 or interactive.full_samples == 0:
            self._denoised_at = None
            return image
        now = time.perf_counter()
        if self._denoised_at is not None and now - self._denoised_at < DENOISE_INTERVAL and not interactive.done:
            return self._denoised
        renderer = interactive.renderer
        try:
            self._denoised = denoise_combined(image, renderer.film.passes(renderer.scene.origin), settings,
                                              prefilter="FAST")
        except DenoiseError as e:
            self.warnings = list(dict.fromkeys(self.warnings + [str(e)]))
            self.params.denoise = False
            return image
        self._denoised_at = now
        last_view["denoised"] = last_view.get("denoised", 0) + 1
        return self._denoised

    def stats_line(self) -> str:
        """The viewport's text, as Cycles': the sample (and the resolution while it is reduced), the device."""
        interactive = self.interactive
        line = f"Warp Trace | Sample {interactive.full_samples}/{interactive.max_samples}"
        if interactive.divider > 1:
            line += f" | 1/{interactive.divider} resolution"
        line += f" | {self.device_name}{kernel_build_note(interactive.renderer)}"
        if self.warnings:
            n = len(self.warnings)
            line += f" | {n} warning{'s' if n != 1 else ''} (F12 lists them)"
        return line

    def close(self) -> None:
        self._worker.shutdown(wait=False, cancel_futures=True)
        for future in self._stale + [self._pending]:
            if future is not None:
                future.add_done_callback(close_result)
        self._stale, self._pending = [], None
        if self.interactive is not None:
            self.interactive.renderer.close()
            self.interactive = None
        self.display = TextureDisplay()

    def _prepare(self, scene) -> None:
        """Have the worker make a renderer of ``scene`` (the one asked for before, if still coming, is dropped)."""
        self.scene = scene
        self.error = None
        if self._pending is not None:
            self._stale.append(self._pending)
        self.stage = "Loading kernels (compiled on first use)"
        self._pending = self._worker.submit(self._make_renderer, scene, self.params)

    def _poll(self, wait: float) -> None:
        """Take the worker's renderer if it is ready (waiting up to ``wait`` seconds), and close the renderers
        of dropped requests."""
        for future in [f for f in self._stale if f.done()]:
            self._stale.remove(future)
            close_result(future)
        future = self._pending
        if future is None:
            return
        try:
            renderer, warnings = future.result(timeout=wait)
        except FutureTimeout:
            return
        except Exception as e:
            self._pending = None
            traceback.print_exc()
            self.error = f"Warp Trace | viewport failed: {type(e).__name__}: {e}"
            return
        self._pending = None
        if self.interactive is not None:
            self.interactive.renderer.close()
        self.warnings = list(dict.fromkeys(self.warnings + warnings + renderer.warnings))
        self.interactive = InteractiveRender(renderer, self.params.samples)
        self.view = None

    # The worker thread.

    def _make_renderer(self, scene, params: RenderParams):
        """(renderer, warnings): Warp started, the device chosen, the kernels compiled or loaded, the scene
        uploaded; all of it here, off Blender's main thread (starting Warp alone takes a second)."""
        init_warp(kernel_cache_dir=params.kernel_cache)
        devices, warning = resolve_devices(params.device, params.cuda_devices)
        warnings = [warning] if warning else []
        if len(devices) > 1:
            warnings.append("the viewport renders on the first GPU only")
        device = devices[0]
        self.device_name = describe_device(device)
        load_kernels(device, features_of(scene, params.pattern, device, data_passes=params.denoise))
        self.stage = f"Building BVH of {scene.num_triangles} triangles"
        renderer, warning = create_renderer(scene, device, max_bounces=params.max_bounces, seed=params.seed,
                                            pattern=params.pattern, geometry_cache=self.cache,
                                            data_passes=params.denoise)
        if warning:
            warnings.append(warning)
            self.device_name = describe_device(renderer.device)
        return renderer, warnings


def close_result(future: Future) -> None:
    """Close the renderer a finished request made (a dropped one's), if it made one."""
    if future.done() and not future.cancelled() and future.exception() is None:
        future.result()[0].close()


class TextureDisplay:
    """The image on the GPU, as a float texture, and the rectangle over the region it is drawn on with the
    builtin image shader, between the engine's display space shader calls (Blender's own viewport example)."""

    def __init__(self):
        self.texture = None
        self._batch = None
        self._batch_size = None

    def upload(self, pixels: np.ndarray) -> None:
        """(h, w, 4) float32 scene-linear premultiplied RGBA, row 0 at the bottom."""
        import gpu

        h, w = pixels.shape[:2]
        data = np.ascontiguousarray(pixels, np.float32).reshape(-1)
        # 32-bit floats: a half float would turn radiance above 65504 (a bright emitter) into infinity.
        self.texture = gpu.types.GPUTexture((w, h), format="RGBA32F", data=gpu.types.Buffer("FLOAT", data.size, data))

    def draw(self, engine, scene, width: int, height: int) -> None:
        """The texture stretched over the region (``width`` x ``height`` pixels), alpha premultiplied."""
        if self.texture is None:
            return
        import gpu
        from gpu_extras.batch import batch_for_shader

        shader = compat.image_shader()
        if self._batch is None or self._batch_size != (width, height):
            corners = ((0, 0), (width, 0), (width, height), (0, height))
            self._batch = batch_for_shader(shader, "TRIS", {"pos": corners,
                                                            "texCoord": ((0, 0), (1, 0), (1, 1), (0, 1))},
                                           indices=((0, 1, 2), (2, 3, 0)))
            self._batch_size = (width, height)
        gpu.state.blend_set("ALPHA_PREMULT")
        engine.bind_display_space_shader(scene)
        shader.uniform_sampler("image", self.texture)
        self._batch.draw(shader)
        engine.unbind_display_space_shader()
        gpu.state.blend_set("NONE")
