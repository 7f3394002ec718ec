"""Merge the sample subsets of one frame, rendered on several machines, into the image one machine makes.

    python tools/merge_chunks.py OUT.exr CHUNK.exr [CHUNK.exr ...] [--frame N]

Each chunk is an EXR that warptrace rendered with Sample Subset on (Render Properties > Sampling > Sample
Subset: the same seed and Samples everywhere, disjoint offsets); its header says which samples it holds
(``warptrace.sample_offset``, ``warptrace.samples``, written by every render). Every channel of the output
(Combined and any pass) is the chunks' mean weighted by their sample counts, which with adaptive sampling off
is the single-machine image to float rounding: every sample's random numbers depend only on the seed, the
pixel and the sample's index. With adaptive sampling on, each chunk stopped its pixels by its own noise, and
the merge weights each chunk by the samples it was asked for: every chunk's pixel is an estimate of the same
value, so the merge is still one, only not the single-machine image and a little noisier than it could be.

Chunk paths may be glob patterns, and ``####`` in any path is the frame number of ``--frame`` padded to four
digits, as Blender names its output, so that a job system can pass one command line per frame. Chunks that
disagree (seed, Samples, pattern, bounces, size) or overlap are refused. Missing samples (a chunk that failed,
or stopped early) are listed, the merge of what is there is written, and the exit status is 3, so that a job
system marks the frame incomplete; re-rendering the missing chunk and merging again completes it.

Needs Python 3 with numpy and OpenEXR (``pip install numpy OpenEXR``).
"""

from __future__ import annotations

import argparse
import glob
import sys
from dataclasses import dataclass

import numpy as np
import OpenEXR

MUST_AGREE = ("warptrace.seed", "warptrace.samples_total", "warptrace.pattern", "warptrace.max_bounces")
"""Header fields that make chunks parts of the same sequence of samples."""

MISSING_SAMPLES = 3


@dataclass
class Chunk:
    path: str
    header: dict
    channels: dict  # name -> (H, W) float32

    def field(self, name: str) -> str:
        value = self.header.get(name)
        if value is None:
            raise ValueError(f"{self.path}: no '{name}' in its header (not a warptrace render, or one from before "
                             "sample subsets)")
        return value.decode() if isinstance(value, bytes) else str(value)

    @property
    def first(self) -> int:
        return int(self.field("warptrace.sample_offset"))

    @property
    def count(self) -> int:
        return int(self.field("warptrace.samples"))


def read_chunk(path: str) -> Chunk:
    with OpenEXR.File(path, separate_channels=True) as f:
        header = dict(f.header())
        channels = {name: np.array(ch.pixels, np.float32) for name, ch in f.channels().items()}
    return Chunk(path, header, channels)


def expand(patterns: list[str], frame: int | None) -> list[str]:
    paths: list[str] = []
    for pattern in patterns:
        if frame is not None:
            pattern = pattern.replace("####", f"{frame:04d}")
        matches = sorted(glob.glob(pattern)) if any(c in pattern for c in "*?[") else [pattern]
        paths += [p for p in matches if p not in paths]
    return paths


def check(chunks: list[Chunk]) -> list[tuple[int, int]]:
    """Raise where chunks are not disjoint parts of one frame's samples; return the missing ranges
    [first, end) of the frame's Samples."""
    first = chunks[0]
    for c in chunks[1:]:
        for name in MUST_AGREE:
            if c.field(name) != first.field(name):
                raise ValueError(f"{c.path} has {name} = {c.field(name)}, {first.path} {first.field(name)}: "
                                 "not subsets of the same render")
        if set(c.channels) != set(first.channels) or any(c.channels[k].shape != first.channels[k].shape
                                                         for k in c.channels):
            raise ValueError(f"{c.path} and {first.path} differ in their channels or size")
    ordered = sorted(chunks, key=lambda c: c.first)
    for a, b in zip(ordered, ordered[1:]):
        if a.first + a.count > b.first:
            raise ValueError(f"{a.path} (samples {a.first}-{a.first + a.count - 1}) and {b.path} (from {b.first}) "
                             "overlap: their samples would count twice")
    total = int(first.field("warptrace.samples_total"))
    missing, at = [], 0
    for c in ordered:
        if c.first > at:
            missing.append((at, c.first))
        at = max(at, c.first + c.count)
    if at < total:
        missing.append((at, total))
    return missing


def merge(chunks: list[Chunk]) -> dict[str, np.ndarray]:
    """Every channel as the chunks' mean weighted by their sample counts (float64 sums, float32 out)."""
    counts = np.array([c.count for c in chunks], np.float64)
    out = {}
    for name in chunks[0].channels:
        total = sum(w * c.channels[name].astype(np.float64) for w, c in zip(counts, chunks))
        out[name] = (total / counts.sum()).astype(np.float32)
    return out


def write(path: str, channels: dict, chunks: list[Chunk], missing: list[tuple[int, int]]) -> None:
    header = {k: v for k, v in chunks[0].header.items()
              if k not in {"channels", "dataWindow", "displayWindow", "chunkCount", "type"}}
    header.update({
        "compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
        "warptrace.sample_offset": str(min(c.first for c in chunks)),
        "warptrace.samples": str(sum(c.count for c in chunks)),
        "warptrace.merged_chunks": str(len(chunks)),
        "warptrace.missing_samples": ", ".join(f"{a}-{b - 1}" for a, b in missing) or "none",
    })
    with OpenEXR.File(header, channels) as f:
        f.write(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out")
    ap.add_argument("chunks", nargs="+")
    ap.add_argument("--frame", type=int, help="replace #### in the paths by this frame number (4 digits)")
    args = ap.parse_args(argv)
    paths = expand(args.chunks, args.frame)
    if not paths:
        print(f"merge_chunks: no chunk matches {args.chunks}", file=sys.stderr)
        return 2
    try:
        chunks = [read_chunk(p) for p in paths]
        missing = check(chunks)
    except (OSError, ValueError) as e:
        print(f"merge_chunks: {e}", file=sys.stderr)
        return 2
    out = args.out.replace("####", f"{args.frame:04d}") if args.frame is not None else args.out
    write(out, merge(chunks), chunks, missing)
    done = sum(c.count for c in chunks)
    total = int(chunks[0].field("warptrace.samples_total"))
    print(f"merge_chunks: {len(chunks)} chunks, {done} of {total} samples, written to {out}")
    if float(chunks[0].field("warptrace.noise_threshold")) > 0:
        print("merge_chunks: the chunks used adaptive sampling: the merge weights each by its sample count, an "
              "estimate of the same image but not the single-machine one")
    if missing:
        ranges = ", ".join(f"{a}-{b - 1}" for a, b in missing)
        print(f"merge_chunks: samples {ranges} are missing: render them (Sample Subset offset and length) and "
              "merge again", file=sys.stderr)
        return MISSING_SAMPLES
    return 0


if __name__ == "__main__":
    sys.exit(main())
