"""Where the first render's wait goes on the CPU (issue 22, cold start): Warp's precompiled header, made once per
process, and the integrator's own compile, under Warp's CPU compile options; and what each option costs in
render speed once compiled.

    .venv/bin/python experiments/compile_cost.py [scene.npz] [--size 128] [--spp 16]

Each configuration runs in a fresh process with an empty kernel cache (WARP_CACHE_PATH), so that every number
is a cold one: the precompiled header (a trivial kernel's first load), then the scene's integrator (Renderer:
compile and upload), then ``--spp`` samples at ``--size`` pixels.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

WARP_DEFAULT = ("-march=native -mllvm=-inline-threshold=9000 -mllvm=-inline-cold-callsite-threshold=3000 "
                "-mllvm=-slp-recursion-max-depth=4")
CONFIGURATIONS = {  # name: (cpu_compiler_flags, optimization_level); None: Warp's own
    "warp default (-O2, high inlining)": (WARP_DEFAULT, 2),
    "LLVM inlining defaults, -O2": (None, 2),
    "LLVM inlining defaults, -O1": (None, 1),
    "LLVM inlining defaults, -O0": (None, 0),
    "generic x86-64 target, -O2": ("", 2),
}

CHILD = r"""
import json, os, sys, time
sys.path.insert(0, ROOT)
import warp as wp
wp.init()
wp.config.cpu_compiler_flags, wp.config.optimization_level = FLAGS, LEVEL
@wp.kernel
def trivial(a: wp.array(dtype=float)):
    a[wp.tid()] = 1.0
t0 = time.perf_counter()
wp.load_module(trivial.module, device="cpu")
t1 = time.perf_counter()
from addon.kernels import Renderer, Scene, render_progressive
scene = Scene.load_npz(SCENE)
scene.width = scene.height = SIZE
renderer = Renderer(scene, device="cpu")
t2 = time.perf_counter()
render_progressive(renderer, samples=1)
t3 = time.perf_counter()
renderer.add_samples(SPP)
t4 = time.perf_counter()
print(json.dumps({"header_s": t1 - t0, "integrator_s": t2 - t1, "first_sample_s": t3 - t2, "samples_s": t4 - t3}))
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", default=os.path.join(ROOT, ".gpu", "bench", "cornell.npz"))
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args(argv)
    print(f"{os.path.basename(args.scene)}, {args.size}² px, {args.spp} spp; every row cold (empty kernel cache)")
    for name, (flags, level) in CONFIGURATIONS.items():
        script = (CHILD.replace("ROOT", repr(ROOT)).replace("FLAGS", repr(flags)).replace("LEVEL", str(level))
                  .replace("SCENE", repr(args.scene)).replace("SIZE", str(args.size)).replace("SPP", str(args.spp)))
        env = dict(os.environ, WARP_CACHE_PATH=tempfile.mkdtemp(prefix="warptrace_cold_"))
        proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
        if proc.returncode != 0:
            print(f"{name:36s} failed: {(proc.stderr.strip().splitlines() or ['?'])[-1]}")
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        print(f"{name:36s} header {r['header_s']:.2f} s + integrator {r['integrator_s']:.2f} s; "
              f"{args.spp} spp {r['samples_s']:.3f} s")


if __name__ == "__main__":
    main()
