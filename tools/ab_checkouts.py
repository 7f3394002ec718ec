"""Two checkouts of warptrace on the same exported scenes: are the images the same to the bit, and how fast is each?

    python tools/ab_checkouts.py OLD_ROOT scene.npz [more.npz] [--device cpu] [--size 64] [--samples 16]
        [--patterns SOBOL_BURLEY RANDOM] [--noise-threshold 0.02] [--repeat 3] [--json out.json]

``OLD_ROOT`` is another checkout (``git worktree add /tmp/old COMMIT``); the other side is the checkout this
script is in. Each side renders in a process of its own, through the public API both have (``addon.kernels``'s
``Scene`` and ``Renderer``, ``render_progressive``), every scene with every pattern: one warm-up pass (the
kernel compiled or loaded), then the timed samples. The film (per-pixel sums, sums of squares, sample counts)
is hashed; the same hash on both sides means the same image to the bit. Sides alternate ``--repeat`` times, so
that a slow spell of the machine hits both alike; speed is the median of M samples/s (pixels x samples per
second). With ``--noise-threshold`` the renders are adaptive (checks at fixed sample counts, so still
deterministic). Each side's set-up (the Renderer made: sanitize, BVHs, upload; and its first pass, one sample)
is timed as well, in seconds (the first scene's includes loading the kernels into the process).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def worker(root: str, scenes: list[str], device: str, size: int, samples: int, patterns: list[str],
           bounces: int, noise_threshold: float) -> None:
    """Render every scene with ``root``'s kernels and print one JSON line each (runs in a child process)."""
    sys.path.insert(0, root)  # that checkout's addon/ first; this one's support/ after it
    sys.path.append(HERE)
    from addon.kernels import Renderer, Scene, render_progressive
    from support.npz import resized

    for path in scenes:
        scene = resized(Scene.load_npz(path), size)
        for pattern in patterns:
            t = time.perf_counter()
            with Renderer(scene, device=device, max_bounces=bounces, seed=1, pattern=pattern) as r:
                r.add_samples(1)
                setup = time.perf_counter() - t
                t = time.perf_counter()
                render_progressive(r, samples, noise_threshold=noise_threshold)
                seconds = time.perf_counter() - t
                film = r.film
                digest = hashlib.sha256()
                for a in (film.sum.numpy(), film.sum_sq.numpy(), film.counts.numpy()):
                    digest.update(a.tobytes())
                pixel_samples = float(film.counts.numpy().sum()) - film.width * film.height
            print(json.dumps({"scene": os.path.basename(path), "pattern": pattern, "digest": digest.hexdigest(),
                              "seconds": seconds, "msamples_per_s": pixel_samples / seconds / 1e6,
                              "setup_seconds": setup}), flush=True)


def run_side(root: str, args) -> list[dict]:
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", root, *args.npz, "--device", args.device,
           "--size", str(args.size), "--samples", str(args.samples), "--bounces", str(args.bounces),
           "--noise-threshold", str(args.noise_threshold), "--patterns", *args.patterns]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=root)
    if out.returncode:
        raise RuntimeError(f"{root}: {out.stderr[-3000:]}")
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("old", nargs="?", help="the other checkout's root")
    ap.add_argument("npz", nargs="*")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--size", type=int, default=64, help="image width (0: the scene's)")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--bounces", type=int, default=8,
                    help="the renderer's max_bounces: diffuse reflections, Cycles' Max Bounces + 1")
    ap.add_argument("--patterns", nargs="*", default=["SOBOL_BURLEY"])
    ap.add_argument("--noise-threshold", type=float, default=0.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker, [os.path.abspath(p) for p in ([args.old] if args.old else []) + args.npz], args.device,
               args.size, args.samples, args.patterns, args.bounces, args.noise_threshold)
        return
    args.npz = [os.path.abspath(p) for p in args.npz]
    sides = {"old": os.path.abspath(args.old), "new": HERE}
    runs: dict[str, list[list[dict]]] = {k: [] for k in sides}
    for _ in range(args.repeat):
        for name, root in sides.items():
            runs[name].append(run_side(root, args))
    rows, same_everywhere = [], True
    for i, first in enumerate(runs["new"][0]):
        digests = {name: {r[i]["digest"] for r in side} for name, side in runs.items()}
        speed = {name: sorted(r[i]["msamples_per_s"] for r in side)[len(side) // 2] for name, side in runs.items()}
        setup = {name: sorted(r[i]["setup_seconds"] for r in side)[len(side) // 2] for name, side in runs.items()}
        same = digests["old"] == digests["new"] and len(digests["new"]) == 1
        same_everywhere &= same
        rows.append({"scene": first["scene"], "pattern": first["pattern"], "same_bits": same,
                     "old_msamples_per_s": speed["old"], "new_msamples_per_s": speed["new"],
                     "new_over_old": speed["new"] / speed["old"],
                     "old_setup_seconds": setup["old"], "new_setup_seconds": setup["new"],
                     "runs": {name: [r[i]["msamples_per_s"] for r in side] for name, side in runs.items()}})
        each = {name: [r[i]["msamples_per_s"] for r in side] for name, side in runs.items()}
        spread = {name: f"{min(v):.3f}-{max(v):.3f}" for name, v in each.items()}
        print(f"{first['scene']:<28} {first['pattern']:<13} same bits: {'yes' if same else 'NO '}  "
              f"M samples/s old {speed['old']:.3f} ({spread['old']})  new {speed['new']:.3f} ({spread['new']})  "
              f"new/old {speed['new'] / speed['old']:.3f}  set-up s old {setup['old']:.3f} new {setup['new']:.3f}",
              flush=True)
    ratios = sorted(r["new_over_old"] for r in rows)
    print(f"{args.device}, {args.size} px wide, {args.samples} samples, {args.repeat} runs a side: "
          f"{'every image the same to the bit' if same_everywhere else 'IMAGES DIFFER'}; new/old speed median "
          f"{ratios[len(ratios) // 2]:.3f} (range {ratios[0]:.3f}-{ratios[-1]:.3f})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": args.device, "size": args.size, "samples": args.samples, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
