"""Speed against error: warptrace, Cycles and Mitsuba 3 on the same scenes, in one run, side by side.

    make bench                     (builds the scenes, installs Mitsuba and matplotlib, runs this)
    .venv/bin/python benchmarks/bench.py [--scenes cornell sun_room] [--budgets 0.5 1 2 4] [--ref-spp 16384] \
        [--out DIR]

For each scene of blend_scenes/bench/ (at its 96 x 96 resolution, with a 1-pixel box filter, the one pixel
filter all three renderers share; the stats record it):
- a converged reference: Cycles at ``--ref-spp`` samples in all, the mean of 8 renders with different seeds
  (cached in benchmarks/results/ref_<scene>_<spp>.exr), with its variance per pixel;
- for each time budget, each renderer's image: warptrace and Cycles through bpy's render call with their
  time limits (CPU, Cycles' settings matched as in tools/render_cycles_reference.py, and both with their
  default adaptive sampling, noise threshold 0.01), Mitsuba 3
  (``llvm_ad_rgb``, the same triangles and camera through benchmarks/mitsuba_scene.py, instances through its
  shapegroup and instance plugins) at the sample count that fits the budget; the seconds are the wall clock
  of the whole render call (for Mitsuba, ``mi.load_dict``, which builds its BVH, and ``mi.render``); at each
  budget the three renderers run back to back;
- relMSE = mean((x - r)² / (r² + 0.01)) over pixels and channels, less the reference's own share (its variance
  over the same weights: metrics.rel_mse), and efficiency = 1 / (relMSE x seconds). The raw figure is kept as
  rel_mse_raw; at 2048 reference samples the reference's noise was a fifth to a third of the 4 s errors.
Also: export and BVH seconds, first-pixel time in a fresh process with a cold and a warm kernel cache
(benchmarks/first_pixel.py), samples and rays per second.
Writes (to ``--out``, default benchmarks/results) bench.json, bench.png (log-log error against time per scene)
and bench.md (the summary table the README shows), with a progress line as it goes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

import addon  # noqa: E402
from addon.engine import compat  # noqa: E402
from addon.engine.errors import ErrorLog  # noqa: E402
from addon.engine.export import export_scene  # noqa: E402
from addon.engine.final_render import last_render  # noqa: E402
from addon.engine.properties import effective_bounces, kernel_bounces  # noqa: E402
from addon.kernels import Renderer  # noqa: E402
from addon.kernels.integrator.features import features_of  # noqa: E402
from addon.kernels.integrator.path import load_kernels  # noqa: E402
from addon.kernels.scene import sanitize_scene  # noqa: E402
from support.cycles import configure_cycles  # noqa: E402
from support.exr import read_exr, write_exr  # noqa: E402
from support.metrics import (  # noqa: E402
    REFERENCE_SPP,
    read_reference,
    reference_path,
    reference_share,
    reference_variance,
    rel_mse,
)

RESULTS = os.path.join(ROOT, "benchmarks", "results")
SCENES = ["cornell", "sun_room", "million", "instanced", "many_lights"]


def progress(text: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {text}", flush=True)


def open_scene(name: str):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "bench", f"{name}.blend"))
    return bpy.context.scene


def render_to_rgb(scene, path: str) -> tuple[np.ndarray, float]:
    compat.set_still_output(scene.render.image_settings, "OPEN_EXR", "32")
    scene.render.use_file_extension = False
    scene.render.filepath = path
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - t
    ch = read_exr(path)
    return np.stack([ch[c] for c in "RGB"], axis=-1), seconds


NOISE_THRESHOLD = 0.01
"""Both renderers' default adaptive sampling threshold, used in the time ladders (not for references)."""


def cycles_render(name: str, budget: float | None, samples: int, tmp: str, seed: int = 0, adaptive: bool = False):
    scene = open_scene(name)
    ours = scene.warptrace
    configure_cycles(scene, samples, effective_bounces(ours), seed, ours.pixel_filter_type, ours.filter_width)
    scene.cycles.time_limit = budget or 0.0
    if adaptive:
        scene.cycles.use_adaptive_sampling = True
        scene.cycles.adaptive_threshold = NOISE_THRESHOLD
        scene.cycles.adaptive_min_samples = 0
    return render_to_rgb(scene, os.path.join(tmp, "cycles.exr"))


def warptrace_render(name: str, budget: float, tmp: str, seed: int = 0, adaptive: bool = True):
    scene = open_scene(name)
    scene.render.engine = "WARPTRACE"
    scene.warptrace.samples = 1 << 24
    scene.warptrace.time_limit = budget
    scene.warptrace.seed = seed
    scene.warptrace.device = "CPU"
    scene.warptrace.use_adaptive_sampling = adaptive
    scene.warptrace.noise_threshold = NOISE_THRESHOLD
    image, seconds = render_to_rgb(scene, os.path.join(tmp, "warptrace.exr"))
    return image, seconds, dict(last_render)


REFERENCE_RENDERS = 8
"""A reference is the mean of this many Cycles renders with different seeds, so that its own noise can be
measured (metrics.reference_variance) and taken out of every relMSE (metrics.rel_mse)."""


def reference(name: str, ref_spp: int, tmp: str) -> tuple[np.ndarray, np.ndarray]:
    """The converged image of a scene and its variance per pixel: Cycles at ``ref_spp`` samples in all, in
    REFERENCE_RENDERS renders (cached in benchmarks/results/ref_<scene>_<spp>.exr, channels R, G, B and
    var.R, var.G, var.B: metrics.read_reference)."""
    path = reference_path(name, ref_spp)
    if os.path.exists(path):
        return read_reference(name, ref_spp)
    per_render = max(1, ref_spp // REFERENCE_RENDERS)
    progress(f"{name}: Cycles reference, {REFERENCE_RENDERS} renders of {per_render} samples (cached for later runs)")
    renders, seconds = [], 0.0
    for k in range(REFERENCE_RENDERS):
        image, s = cycles_render(name, None, per_render, tmp, seed=101 + k)
        renders.append(image)
        seconds += s
    ref, var = reference_variance(np.stack(renders))
    write_exr(path, {**{c: ref[..., i] for i, c in enumerate("RGB")},
                     **{"var." + c: var[..., i] for i, c in enumerate("RGB")}})
    progress(f"{name}: reference took {seconds:.0f} s")
    return ref, var


def scene_stats(name: str) -> dict:
    """Export, BVH and first-pixel times of warptrace, and the scene's size."""
    scene = open_scene(name)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    t = time.perf_counter()
    exported = export_scene(depsgraph, ErrorLog())
    export_s = time.perf_counter() - t
    # Kernels first, the native build (compiled or loaded from the cache): their time is the first-pixel
    # measurement's, and every timed render runs this machine's build, not the shipped portable one.
    load_kernels("cpu", features_of(sanitize_scene(exported)[0]), portable=False)
    t = time.perf_counter()
    r = Renderer(exported, device="cpu", max_bounces=kernel_bounces(scene.warptrace))
    setup_s = time.perf_counter() - t
    t = time.perf_counter()
    r.add_samples(1)
    first_pixel_s = time.perf_counter() - t
    r.close()
    first = first_pixel_times(exported)
    triangles = int(exported.num_triangles + len(exported.instances.triangles))
    drawn = int(exported.num_triangles + sum(
        int(exported.instances.mesh_triangle_start[m + 1] - exported.instances.mesh_triangle_start[m])
        for m in exported.instances.instance_mesh))
    return {"export_s": export_s, "sanitize_bvh_upload_s": setup_s, "first_pass_1spp_s": first_pixel_s,
            "first_pixel_cold_s": first["cold"], "first_pixel_warm_s": first["warm"],
            "first_pixel_cold_compile_s": first["cold_compile"], "first_pixel_cold_build": first["cold_build"],
            "triangles_stored": triangles, "triangles_drawn": drawn, "lights": len(exported.lights),
            "pixel_filter": f"{exported.film.filter_type} {exported.film.filter_width:g} px",
            "width": exported.width, "height": exported.height}


def first_pixel_times(exported) -> dict:
    """Seconds from creating the renderer to the first sample, in a fresh process: with an empty kernel cache
    ("cold": the package's portable kernels where it ships them for the scene, "cold_build" says which build
    ran), then with that cache (warm: this machine's build, which the cold run compiled in the background),
    and with another empty cache and no portable kernels ("cold_compile": Warp compiles before the first
    sample)."""
    import subprocess

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "scene.npz")
        exported.save_npz(path)
        for key, cache, extra in (("cold", "kernels", []), ("warm", "kernels", []),
                                  ("cold_compile", "kernels_compiled", ["--no-portable"])):
            res = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "first_pixel.py"), path,
                                  "--cache", os.path.join(tmp, cache)] + extra, capture_output=True, text=True)
            line = [ln for ln in res.stdout.splitlines() if ln.startswith("{")]
            run = json.loads(line[-1]) if line else {}
            out[key] = run.get("first_pixel_s", float("nan"))
            out[f"{key}_build"] = run.get("kernel_build")
    return out


class MitsubaLadder:
    """Mitsuba 3 (llvm_ad_rgb) on one scene, rendered at one time budget after another: the sample count for a
    budget comes from the seconds per sample measured so far (Mitsuba has no time limit of its own)."""

    def __init__(self, name: str):
        from addon.kernels.scene import Scene
        from benchmarks.mitsuba_scene import call_mode

        bounces = kernel_bounces(open_scene(name).warptrace)  # Mitsuba's max_depth counts as the kernel does
        exported = export_scene(bpy.context.evaluated_depsgraph_get(), ErrorLog())
        with tempfile.TemporaryDirectory() as tmp:
            exported.save_npz(os.path.join(tmp, "s.npz"))
            exported = Scene.load_npz(os.path.join(tmp, "s.npz"))
        self.scene, self.bounces, self.renders = exported, bounces, 0
        # Instances through Mitsuba's shapegroup and instance, with Dr.Jit's evaluated calls from
        # mitsuba_scene.EVALUATED_CALLS_MIN_INSTANCES on (symbolic ones trace in time quadratic in them).
        self.calls = call_mode(exported)
        # One small render to warm up Mitsuba's JIT and measure seconds per sample.
        _, t1, _ = self._render(4, warmup=True)
        self.per_spp = max(t1 / 4, 1e-4)

    def _render(self, spp: int, **options):
        from benchmarks.mitsuba_scene import render_mitsuba

        return render_mitsuba(self.scene, spp, self.bounces, seed=self.renders, **options)

    def render(self, budget: float) -> dict:
        spp = max(1, int(budget / self.per_spp))
        image, seconds, load_seconds = self._render(spp)
        self.renders += 1
        self.per_spp = 0.5 * (self.per_spp + seconds / spp)
        # Loading (the BVH build) counts, as it does in the other two renderers' render calls.
        return {"budget": budget, "spp": spp, "seconds": seconds + load_seconds, "load_seconds": load_seconds,
                "calls": self.calls, "image": image[::-1]}  # top row first


def run(scenes: list[str], budgets: list[float], ref_spp: int, with_mitsuba: bool) -> dict:
    if not hasattr(bpy.types.Scene, "warptrace"):
        addon.register()
    results = {"machine": f"{platform.node()} ({os.cpu_count()} CPUs)", "budgets": budgets, "scenes": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in scenes:
            ref, ref_var = reference(name, ref_spp, tmp)
            entry = {"stats": scene_stats(name), "runs": []}
            # The reference's own relMSE: what a perfect image would score against it, taken out of every run's.
            share = reference_share(ref, ref_var)
            entry["stats"]["reference"] = {"renderer": "cycles", "spp": ref_spp, "renders": REFERENCE_RENDERS,
                                           "own_rel_mse": share}

            def errors(image: np.ndarray) -> dict:
                raw = rel_mse(image, ref)
                return {"rel_mse": raw - share, "rel_mse_raw": raw}

            progress(f"{name}: {entry['stats']}")
            mitsuba = None
            if with_mitsuba:
                try:
                    mitsuba = MitsubaLadder(name)
                except NotImplementedError as e:
                    entry["mitsuba_skipped"] = str(e)
                    progress(f"{name}: mitsuba skipped: {e}")
            # All renderers at one budget, back to back, so that a slow spell of the machine hits them alike.
            for b in budgets:
                for adaptive in (True, False):
                    variant = "adaptive" if adaptive else "plain"
                    img, secs, info = warptrace_render(name, b, tmp, seed=len(entry["runs"]), adaptive=adaptive)
                    entry["runs"].append({"renderer": "warptrace", "variant": variant, "budget": b, "seconds": secs,
                                          "spp": int(info.get("samples", 0)),
                                          "mean_pixel_spp": info.get("mean_pixel_samples"),
                                          "trace_seconds": info.get("seconds"), "rays": info.get("rays"),
                                          **errors(img)})
                    img, secs = cycles_render(name, b, 1 << 20, tmp, seed=1 + len(entry["runs"]), adaptive=adaptive)
                    entry["runs"].append({"renderer": "cycles", "variant": variant, "budget": b, "seconds": secs,
                                          **errors(img)})
                    progress(f"{name}: budget {b} s, {variant}: warptrace relMSE {entry['runs'][-2]['rel_mse']:.3g} "
                             f"in {entry['runs'][-2]['seconds']:.2f} s, cycles {entry['runs'][-1]['rel_mse']:.3g} in "
                             f"{entry['runs'][-1]['seconds']:.2f} s")
                if mitsuba is not None:
                    m = mitsuba.render(b)
                    entry["runs"].append({"renderer": "mitsuba", "variant": "plain", "budget": b,
                                          "seconds": m["seconds"], "load_seconds": m["load_seconds"], "spp": m["spp"],
                                          "jit_calls": m["calls"], **errors(m["image"])})
                    progress(f"{name}: budget {b} s: mitsuba {m['spp']} spp relMSE {entry['runs'][-1]['rel_mse']:.3g} "
                             f"in {m['seconds']:.2f} s")
            for run_ in entry["runs"]:
                run_["efficiency"] = 1.0 / (run_["rel_mse"] * run_["seconds"])
            results["scenes"][name] = entry
    return results


def best_efficiency(entry: dict) -> dict:
    """Per renderer, the median efficiency over the ladder of its better variant (adaptive sampling on or
    off): each renderer is compared at its best."""
    out = {}
    for who in ("warptrace", "cycles", "mitsuba"):
        medians = []
        for variant in ("adaptive", "plain"):
            vals = [r["efficiency"] for r in entry["runs"] if r["renderer"] == who and r.get("variant") == variant]
            if vals:
                medians.append(float(np.median(vals)))
        out[who] = max(medians) if medians else None
    return out


def summary(results: dict) -> str:
    """Markdown: per scene, each renderer's median efficiency over the ladder and warptrace's ratio to the
    better of the others; then warptrace's costs per scene."""
    filters = sorted({e["stats"].get("pixel_filter", "?") for e in results["scenes"].values()})
    lines = ["Median efficiency 1 / (relMSE x seconds) over the time ladder; warptrace and Cycles each with the "
             f"better of adaptive sampling on (threshold 0.01) and off; pixel filter {', '.join(filters)}.", "",
             "| scene | warptrace | Cycles | Mitsuba 3 | warptrace / Cycles | warptrace / Mitsuba |",
             "| --- | --- | --- | --- | --- | --- |"]

    def fmt(v, f="{:.3g}"):
        return f.format(v) if v is not None and np.isfinite(v) else "—"

    for name, entry in results["scenes"].items():
        eff = best_efficiency(entry)
        ratio = {k: eff["warptrace"] / eff[k] if eff[k] and eff["warptrace"] else None for k in ("cycles", "mitsuba")}
        lines.append(f"| {name} | {fmt(eff['warptrace'])} | {fmt(eff['cycles'])} | {fmt(eff['mitsuba'])} | "
                     f"{fmt(ratio['cycles'], '{:.2f}×')} | {fmt(ratio['mitsuba'], '{:.2f}×')} |")
    lines += ["", "| scene | triangles drawn | export s | BVH + upload s | first pixel cold / warm s | "
              "cold, nothing shipped s | M samples/s | M rays/s |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, entry in results["scenes"].items():
        st = entry["stats"]
        runs = [r for r in entry["runs"] if r["renderer"] == "warptrace" and r.get("variant") == "plain"
                and r.get("trace_seconds")]
        pixels = st["width"] * st["height"]
        sps = np.median([pixels * r["mean_pixel_spp"] / r["trace_seconds"] for r in runs]) / 1e6 if runs else None
        rps = np.median([r["rays"] / r["trace_seconds"] for r in runs]) / 1e6 if runs else None
        lines.append(f"| {name} | {st['triangles_drawn']:,} | {st['export_s']:.2f} | "
                     f"{st['sanitize_bvh_upload_s']:.2f} | "
                     f"{fmt(st.get('first_pixel_cold_s'), '{:.2f}')}"
                     f"{' (portable)' if st.get('first_pixel_cold_build') == 'portable' else ''} / "
                     f"{fmt(st.get('first_pixel_warm_s'), '{:.2f}')} | "
                     f"{fmt(st.get('first_pixel_cold_compile_s'), '{:.1f}')} | "
                     f"{fmt(sps, '{:.2f}')} | {fmt(rps, '{:.1f}')} |")
    rows = [r for r in results.get("scaling_cpu", []) if "error" not in r]
    if rows:
        lines += ["", "| triangles | export s | BVH + upload s | first pass s | M samples/s | M rays/s | "
                  "peak host MiB |", "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in rows:
            lines.append(f"| {r['triangles']:,} | {r.get('export_s', float('nan')):.2f} | "
                         f"{r['sanitize_bvh_upload_s']:.2f} | {r['first_pass_s']:.3f} | "
                         f"{r['samples_per_s'] / 1e6:.2f} | {r['rays_per_s'] / 1e6:.1f} | "
                         f"{r['peak_rss_bytes'] / 2**20:.0f} |")
    return "\n".join(lines)


def plot(results: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results["scenes"])
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names):
        for who, variant, style in (("warptrace", "adaptive", "o-"), ("warptrace", "plain", "o:"),
                                    ("cycles", "adaptive", "s-"), ("cycles", "plain", "s:"),
                                    ("mitsuba", "plain", "^-")):
            runs = [r for r in results["scenes"][name]["runs"] if r["renderer"] == who and r.get("variant") == variant]
            if runs:
                label = who if who == "mitsuba" else f"{who} ({variant})"
                ax.loglog([r["seconds"] for r in runs], [r["rel_mse"] for r in runs], style, label=label)
        ax.set_title(name)
        ax.set_xlabel("seconds (whole render call)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("relMSE")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="*", default=SCENES)
    ap.add_argument("--budgets", nargs="*", type=float, default=[0.5, 1.0, 2.0, 4.0])
    ap.add_argument("--ref-spp", type=int, default=REFERENCE_SPP,
                    help="samples of the Cycles reference in all (REFERENCE_RENDERS renders)")
    ap.add_argument("--no-mitsuba", action="store_true")
    ap.add_argument("--scaling-max", type=int, default=10_000_000,
                    help="largest triangle count of the growth measurement (0: skip it)")
    ap.add_argument("--out", default=RESULTS, help="folder of bench.json, bench.md and bench.png (references stay "
                    "cached in benchmarks/results): another one keeps a run of some scenes from replacing the "
                    "whole bench's results")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    results = run(args.scenes, args.budgets, args.ref_spp, not args.no_mitsuba)
    if args.scaling_max:
        from benchmarks.scaling import run as scaling_run

        progress("growth with triangle count (benchmarks/scaling.py)")
        results["scaling_cpu"] = scaling_run("cpu", args.scaling_max, export=True)
    with open(os.path.join(args.out, "bench.json"), "w") as f:
        json.dump(results, f, indent=1)
    table = summary(results)
    with open(os.path.join(args.out, "bench.md"), "w") as f:
        f.write(table + "\n")
    try:
        plot(results, os.path.join(args.out, "bench.png"))
    except ImportError:
        progress("matplotlib is not installed: no plot")
    print(table)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else None)
