"""A final (F12 / command-line) render: export, upload, progressive passes into Blender's render result.

The Render window refreshes about once a second, the progress bar and the stats line follow the samples,
Esc (``test_break``) stops the render and keeps the partial image. Nothing in here raises into Blender: a
problem becomes a message through ``RenderEngine.report``.
"""

from __future__ import annotations

import threading
import traceback

from ..kernels import describe_device, render_progressive
from ..kernels.geometry.persistent import GeometryCache
from ..kernels.integrator.features import features_of
from ..kernels.integrator.path import load_kernels
from ..kernels.render.devices import resolve_devices
from ..kernels.render.multidevice import MultiDeviceRenderer
from ..kernels.render.renderer import create_renderer
from ..kernels.runtime import init_warp
from . import compat, preview
from .denoising import DenoiseError, denoise_combined
from .errors import ErrorLog, ExportError
from .export import export_scene
from .passes import needs_data_passes, requested_passes, write_passes
from .properties import effective_bounces, kernel_bounces

UPDATE_INTERVAL = 1.0

last_render: dict = {}
"""Samples, seconds, device and stop reason of the last render in this Blender session (for scripts)."""


def render(engine, depsgraph, interrupted: threading.Event) -> None:
    """Renders, stopped by Esc (``test_break``) or by ``interrupted``, which a Ctrl+C sets (the engine puts
    interrupt.interrupt_stops in place before it imports this module)."""
    try:
        _render(engine, depsgraph, lambda: interrupted.is_set() or engine.test_break())
    except Exception as e:  # never take Blender down: say what went wrong
        traceback.print_exc()
        engine.report({"ERROR"}, f"Warp Trace: render failed: {type(e).__name__}: {e}")


def sample_subset(settings) -> tuple[int, int]:
    """(first sample index, number of samples) this render takes: all Samples, or with Sample Subset on the
    part of them from Offset, Length long (as Cycles clips it to Samples)."""
    if not settings.use_sample_subset:
        return 0, settings.samples
    first = settings.sample_offset
    return first, max(0, min(first + settings.sample_subset_length, settings.samples) - first)


def _render(engine, depsgraph, should_stop) -> None:
    init_warp(kernel_cache_dir=compat.kernel_cache_dir())  # Warp's kernels go to Blender's user folder
    # Material, light and world thumbnails: their own settings, and quiet (preview.py).
    engine, settings = preview.adapt(engine, depsgraph.scene_eval.warptrace)
    first_sample, samples = sample_subset(settings)
    if samples == 0:
        engine.report({"ERROR"}, f"Warp Trace: the Sample Subset's offset ({first_sample}) is not below Samples "
                                 f"({settings.samples}): no sample to render")
        return
    log = ErrorLog()
    engine.update_stats("", "Warp Trace | Exporting scene")
    try:
        scene = export_scene(depsgraph, log)
    except ExportError as e:
        log.report_to(engine)
        engine.report({"ERROR"}, f"Warp Trace: {e}")
        return
    # The render result must have the size Blender expects for this render.
    scene.width, scene.height = engine.resolution_x, engine.resolution_y
    if cancelled_before_sampling(engine, should_stop, log):
        return

    devices, data_passes, kernels = render_kernels(scene, depsgraph, log)
    device_name = " + ".join(describe_device(d) for d in devices)
    engine.update_stats("", f"Warp Trace | Loading kernels (compiled on first use) | {device_name}")
    loaded, _ = run_cancellable(lambda: [load_kernels(d, f) for d, f in kernels], should_stop)
    if cancelled_before_sampling(engine, lambda: not loaded or should_stop(), log):
        return
    engine.update_stats("", f"Warp Trace | Building BVH of {scene.num_triangles} triangles | {device_name}")
    cache = persistent_geometry(engine, depsgraph.scene_eval.render.use_persistent_data and len(devices) == 1)

    def build():
        if len(devices) > 1:
            return MultiDeviceRenderer(scene, devices, max_bounces=kernel_bounces(settings), seed=settings.seed,
                                       pattern=settings.sampling_pattern, sample_offset=first_sample), None
        return create_renderer(scene, devices[0], max_bounces=kernel_bounces(settings), seed=settings.seed,
                               pattern=settings.sampling_pattern, geometry_cache=cache,
                               sample_offset=first_sample, data_passes=data_passes)

    built, made = run_cancellable(build, should_stop, abandon=lambda made: made[0].close())
    if cancelled_before_sampling(engine, lambda: not built, log):
        return
    renderer, warning = made
    if warning:
        log.warn(warning)
        device_name = describe_device(renderer.device)
    try:
        for message in renderer.warnings:
            log.warn(message)
        log.report_to(engine)
        outcome = _render_passes(engine, renderer, settings, device_name, first_sample, samples,
                                 len(log.messages), should_stop, depsgraph)
        last_render.clear()
        mean_samples = float(renderer.film.pixel_samples().mean())
        last_render.update(samples=outcome.samples_done, seconds=outcome.seconds, device=device_name,
                           stopped_by=outcome.stopped_by, triangles=renderer.scene.num_triangles,
                           mean_pixel_samples=mean_samples, rays=renderer.film.num_rays(),
                           reused_geometry=bool(getattr(renderer, "reused_geometry", False)))
        bad = renderer.film.num_bad_samples()
        if bad:
            engine.report({"WARNING"}, f"Warp Trace: {bad} non-finite samples were discarded (counted as black)")
        adaptive = f" (adaptive: {mean_samples:.1f} per pixel on average)" if settings.use_adaptive_sampling else ""
        ending = {"cancel": " (cancelled)", "noise_threshold": " (every pixel below the noise threshold)"}
        kept = " (BVHs kept from the last render: Persistent Data)" if last_render["reused_geometry"] else ""
        subset = f" (samples {first_sample} to {first_sample + outcome.samples_done - 1} of {settings.samples})" \
            if settings.use_sample_subset else ""
        engine.report({"INFO"}, f"Warp Trace: {outcome.samples_done} samples{subset}{adaptive} in "
                                f"{outcome.seconds:.2f} s on {device_name}" + ending.get(outcome.stopped_by, "") + kept)
    finally:
        renderer.close()


def render_kernels(scene, depsgraph, log: ErrorLog):
    """(devices, whether data passes are recorded, [(device, Features)]): where the render of the exported
    ``scene`` runs, and the integrator kernels it needs there (also what warmup.py compiles ahead)."""
    settings = depsgraph.scene_eval.warptrace
    devices, warning = resolve_devices(settings.device, settings.cuda_devices)
    if warning:
        log.warn(warning)
    data_passes = needs_data_passes(depsgraph.scene_eval, depsgraph.view_layer)
    if data_passes and len(devices) > 1:
        log.warn("the Depth, Position, Normal, Emission and denoising passes and Denoise need one device: "
                 "rendering on the first GPU only (set Device to CUDA)")
        devices = devices[:1]
    kernels = [(d, features_of(scene, settings.sampling_pattern, d, data_passes=data_passes)) for d in devices]
    return devices, data_passes, kernels


CANCEL_POLL_SECONDS = 0.05
"""How often a stage that runs in a thread of its own looks for Esc (well within the half second a user waits)."""


def run_cancellable(work, should_stop, abandon=None) -> tuple[bool, object]:
    """``work()`` in a thread of its own while this thread looks for a stop every CANCEL_POLL_SECONDS: (True,
    its result), or (False, None) as soon as ``should_stop()`` is true. Work that was stopped goes on to its
    end in its thread (so kernels being compiled are compiled for the next render) and its result then goes
    to ``abandon``. An exception of ``work`` is raised here."""
    done = threading.Event()
    outcome: dict = {}
    lock = threading.Lock()

    def run():
        try:
            outcome["result"] = work()
        except BaseException as e:  # handed to the waiting thread
            outcome["error"] = e
        with lock:
            done.set()
            left = outcome.get("abandoned", False)
        if left and abandon is not None and "result" in outcome:
            abandon(outcome["result"])

    threading.Thread(target=run, name="warptrace-setup", daemon=True).start()
    while not done.wait(CANCEL_POLL_SECONDS):
        if should_stop():
            with lock:
                if not done.is_set():
                    outcome["abandoned"] = True
                    return False, None
            break
    if "error" in outcome:
        raise outcome["error"]
    return True, outcome["result"]


def persistent_geometry(engine, keep: bool) -> GeometryCache | None:
    """The engine's geometry cache where Persistent Data is on (Blender then keeps this engine between renders,
    so the cache lives as long as Blender keeps the data); None, and the cache dropped, where it is off."""
    if not keep:
        engine.warptrace_geometry = None
        return None
    cache = getattr(engine, "warptrace_geometry", None)
    if cache is None:
        cache = engine.warptrace_geometry = GeometryCache()
    return cache


def stats_line(progress, samples: int, device_name: str, warnings: int = 0) -> str:
    """What the render window's header says while sampling, in Cycles' words: the sample, the time remaining
    (from the progress so far), the device, and how many warnings the Info editor holds."""
    remaining = ""
    if 0.0 < progress.fraction < 1.0:
        remaining = f"Remaining:{clock(progress.elapsed * (1.0 - progress.fraction) / progress.fraction)} | "
    said = f" | {warnings} warning{'s' if warnings != 1 else ''} (see the Info editor)" if warnings else ""
    return f"Warp Trace | {remaining}Sample {progress.samples_done}/{samples} | {device_name}{said}"


def kernel_build_note(renderer) -> str:
    """What the header adds while the render runs the package's portable kernels (kernels/portable.py)."""
    return " | Portable kernels (compiling this CPU's)" if getattr(renderer, "kernel_build", "") == "portable" else ""


def clock(seconds: float) -> str:
    """Seconds as Blender writes a duration: [H:]MM:SS.ss."""
    minutes, s = divmod(max(seconds, 0.0), 60.0)
    hours, minutes = divmod(int(minutes), 60)
    return f"{hours}:{minutes:02d}:{s:05.2f}" if hours else f"{minutes:02d}:{s:05.2f}"


def cancelled_before_sampling(engine, should_stop, log: ErrorLog) -> bool:
    """Whether the user stopped the render (Esc, Ctrl+C) while it was being set up: then said, and nothing more
    is done (the kernels loaded so far stay compiled for the next render)."""
    if not should_stop():
        return False
    log.report_to(engine)
    engine.report({"INFO"}, "Warp Trace: cancelled before the first sample")
    return True


def _render_passes(engine, renderer, settings, device_name, first_sample: int, samples: int, warnings: int,
                   should_stop, depsgraph):
    # begin_result's rectangle is relative to the render region (Blender's border), which the film covers.
    width, height = renderer.region[2], renderer.region[3]
    result = engine.begin_result(0, 0, width, height)
    combined = result.layers[0].passes["Combined"]

    memory = renderer.device_bytes() / 2**20

    def on_update(progress):
        compat.write_pass(combined, renderer.film.rgba())
        engine.update_result(result)
        engine.update_progress(progress.fraction)
        # Blender shows its own Time; Cycles adds Remaining and its memory (update_memory_stats, in MiB).
        engine.update_memory_stats(memory_used=memory, memory_peak=memory)
        engine.update_stats("", stats_line(progress, samples, device_name + kernel_build_note(renderer), warnings))

    try:
        outcome = render_progressive(
            renderer, samples, settings.time_limit, on_update=on_update, should_stop=should_stop,
            update_interval=UPDATE_INTERVAL,
            noise_threshold=settings.noise_threshold if settings.use_adaptive_sampling else 0.0,
            adaptive_min_samples=settings.adaptive_min_samples)
        write_final_passes(engine, result.layers[0], renderer.film, renderer.scene.origin, depsgraph)
    finally:
        engine.end_result(result)
    # Metadata goes on the frame's whole result (as Cycles stamps its own), which is what Blender saves.
    whole = engine.get_result()
    for key, value in render_metadata(settings, first_sample, outcome).items():
        whole.stamp_data_add_field(key, value)
    return outcome


def write_final_passes(engine, layer, film, origin, depsgraph) -> None:
    """The passes besides Combined that the view layer asks for, once the samples are done; with Denoise on,
    Combined denoised (the noisy image kept in Noisy Image). A denoiser that cannot run is said, and the noisy
    image stays."""
    scene, view_layer = depsgraph.scene_eval, depsgraph.view_layer
    settings = scene.warptrace
    if not requested_passes(scene, view_layer) and not settings.use_denoising:
        return
    rgba = film.rgba()
    images = film.passes(origin)
    images["Noisy Image"] = rgba
    write_passes(layer, images)
    if settings.use_denoising:
        engine.update_stats("", "Warp Trace | Denoising")
        try:
            compat.write_pass(layer.passes["Combined"], denoise_combined(rgba, images, settings))
        except DenoiseError as e:
            engine.report({"WARNING"}, f"Warp Trace: {e}; the image is not denoised")


def render_metadata(settings, first_sample: int, outcome) -> dict[str, str]:
    """What a render writes into its image's metadata (an EXR's header, as Cycles writes "cycles.*" fields):
    which samples of which sequence it holds, so that tools/merge_chunks.py can add subsets of one frame."""
    threshold = settings.noise_threshold if settings.use_adaptive_sampling else 0.0
    return {
        "warptrace.sample_offset": str(first_sample), "warptrace.samples": str(outcome.samples_done),
        "warptrace.samples_total": str(settings.samples), "warptrace.seed": str(settings.seed),
        "warptrace.pattern": settings.sampling_pattern, "warptrace.max_bounces": str(effective_bounces(settings)),
        "warptrace.noise_threshold": f"{threshold:g}", "warptrace.stopped_by": outcome.stopped_by,
    }
