"""Where the CPU integrator spends its time, by inlined function and source line: ``perf`` samples of a render,
mapped onto the integrator's object file built with line tables.

    .venv/bin/python experiments/profile_cpu_kernel.py .gpu/bench/sun_room.npz [--spp 64] [--top 30]

Warp loads CPU modules into memory of its own (perf sees "[JIT]" or a perf map, without symbols), and everything
on the hot path is inlined into the kernel. So this script renders in a child process, under ``perf record``, an
integrator built with ``-debug-info-kind=line-tables-only`` added to its flags (in a kernel cache of its own, so
the product's cache never holds it); the child reports where the kernel's entry point was loaded, which, with
the entry's offset in the object file, maps every sample's address onto the object, and ``addr2line -i`` gives
each address's chain of inlined functions. Prints the share of samples per function (inclusive: anywhere in the
chain; self: innermost) and per source line. One thread, so that the shares are of one core's time.

The child replaces ``integrator.path.integrator_flags`` in its own process: an experiment's build, never the
product's (whose flags are options.RenderOptions.cpu_inline_threshold's).
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import glob
import os
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

LINE_TABLES = "-debug-info-kind=line-tables-only -dwarf-version=4"


def child(npz: str, spp: int, cache: str, info: str) -> None:
    """Render ``npz`` for ``spp`` samples on one thread with the line-table build; write "object address"."""
    import dataclasses

    import warp as wp

    wp.config.kernel_cache_dir = cache
    os.environ["WARPTRACE_PORTABLE_KERNELS"] = ""
    import addon.kernels.integrator.path as path
    from addon.kernels import Renderer, Scene
    from addon.kernels.options import DEFAULT_OPTIONS
    from addon.kernels.portable import integrator_flags, module_folder

    path.integrator_flags = lambda portable, threshold: f"{integrator_flags(portable, threshold)} {LINE_TABLES}"
    options = dataclasses.replace(DEFAULT_OPTIONS, portable_kernels=False)
    with Renderer(Scene.load_npz(npz), device="cpu", max_bounces=8, options=options, threads=1) as r:
        r.add_samples(1)
        module = r.kernel.module
        hooks = module.execs[next(iter(module.execs))].get_kernel_hooks(r.kernel)
        address = ctypes.cast(hooks.forward, ctypes.c_void_p).value
        objects = glob.glob(os.path.join(wp.config.kernel_cache_dir, module_folder(module), "*.o"))
        with open(info, "w") as f:
            f.write(f"{objects[0]} {address}\n")
        t = time.perf_counter()
        r.add_samples(spp)
        print(f"{spp} spp in {time.perf_counter() - t:.2f} s", flush=True)


def inline_chains(obj: str, offsets: list[int]) -> dict[int, list[tuple[str, str]]]:
    """addr2line's inlined (function, file:line) chain of each offset, innermost first."""
    out = subprocess.run(["addr2line", "-e", obj, "-a", "-f", "-i", "-C"] + [hex(o) for o in offsets],
                         capture_output=True, text=True, check=True).stdout.splitlines()
    chains: dict[int, list] = {}
    groups: dict[int, list[str]] = {}
    current = None
    for line in out:  # an address, then (function, location) pairs
        if re.fullmatch(r"0x[0-9a-f]+", line):
            current = int(line, 16)
            groups[current] = []
        elif current is not None:
            groups[current].append(line)
    for offset, g in groups.items():
        chains[offset] = [(g[i].split("(")[0], g[i + 1]) for i in range(0, len(g) - 1, 2)]
    return chains


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("npz")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.npz, args.spp, *args.child)
        return
    with tempfile.TemporaryDirectory() as tmp:
        cache, info, data = os.path.join(tmp, "cache"), os.path.join(tmp, "info"), os.path.join(tmp, "perf.data")
        subprocess.run(["perf", "record", "-F", "4000", "-o", data, sys.executable, __file__, args.npz, "--spp",
                        str(args.spp), "--child", cache, info], check=True)
        obj, address = open(info).read().split()
        entry = next(int(line.split()[0], 16) for line in subprocess.run(
            ["nm", obj], capture_output=True, text=True, check=True).stdout.splitlines()
            if line.endswith("_cpu_forward"))
        base = int(address) - entry
        samples = subprocess.run(["perf", "script", "-i", data, "-F", "ip"], capture_output=True, text=True,
                                 check=True).stdout.split()
        offsets = [int(s, 16) - base for s in samples]
        size = os.path.getsize(obj)
        counts = collections.Counter(o for o in offsets if 0 <= o < size)
        chains = inline_chains(obj, sorted(counts))
    total = sum(counts.values())
    inclusive, innermost, lines = collections.Counter(), collections.Counter(), collections.Counter()
    for offset, n in counts.items():
        chain = chains.get(offset) or [("??", "?")]
        innermost[chain[0][0]] += n
        lines[chain[0][1]] += n
        for name in {f for f, _ in chain}:
            inclusive[name] += n
    print(f"{total} samples in the integrator ({len(samples)} in the process)")
    for title, table in (("inclusive", inclusive), ("self", innermost), ("line", lines)):
        print(f"--- {title}")
        for name, n in table.most_common(args.top):
            print(f"{100 * n / total:5.1f}%  {name[:120]}")


if __name__ == "__main__":
    main()
