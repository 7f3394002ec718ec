"""Which triangles sanitize keeps: validate.usable_triangles decides in float32 where it can and must agree with
the rule it shortcuts (a positive float64 area that float32 can hold, and a nonzero, finite float32 cross
product) on every triangle, near-degenerate ones included."""

from __future__ import annotations

import numpy as np

from addon.kernels.runtime import PARALLEL_LAUNCH
from addon.kernels.scene.validate import cross_length, triangle_areas, usable_triangles


def full_rule(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    v = v.astype(np.float32)
    with np.errstate(invalid="ignore", over="ignore"):
        area = triangle_areas(v, t)
        c = cross_length(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        return (area > 0) & (area.astype(np.float32) > 0) & (c > 0) & np.isfinite(c)


def test_named_cases():
    cases = {
        "plain": ([0, 0, 0], [1, 0, 0], [0, 1, 0], True),
        "repeated vertex": ([0, 0, 0], [1, 0, 0], [1, 0, 0], False),
        "collinear": ([0, 0, 0], [1, 1, 1], [2, 2, 2], False),
        "1 mm wide, 1e4 m from the origin": ([1e4, 1e4, 0], [1e4 + 1e-3, 1e4, 0], [1e4, 1e4 + 1e-3, 0], True),
        "area below float32's smallest": ([0, 0, 0], [1e-23, 0, 0], [0, 1e-23, 0], False),
        "cross product overflows float32": ([0, 0, 0], [1e20, 0, 0], [0, 1e20, 0], False),
    }
    v = np.array([p for a, b, c, _ in cases.values() for p in (a, b, c)], np.float32)
    t = np.arange(len(v), dtype=np.int64).reshape(-1, 3)
    got = usable_triangles(v, t)
    assert dict(zip(cases, got.tolist())) == {k: c[3] for k, c in cases.items()}
    assert np.array_equal(got, full_rule(v, t))


def test_agrees_with_the_float64_rule_near_degeneracy():
    """Third vertices pushed off the line through the first two by 0 to 1e-3 of the edge, at scales from
    1e-20 to 1e15 and offsets up to 1e6: the shortcut must never decide otherwise than the full rule. As many
    triangles as make the classifying kernel run in slices (one per core), so that the slices' seams are
    checked too."""
    rng = np.random.default_rng(7)
    n = PARALLEL_LAUNCH + 20_000
    scale = 10.0 ** rng.uniform(-20, 15, n)
    offset = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-3, 6, (n, 1))
    a = offset + rng.normal(size=(n, 3)) * scale[:, None]
    b = offset + rng.normal(size=(n, 3)) * scale[:, None]
    s = rng.uniform(-1, 2, (n, 1))
    off_line = rng.normal(size=(n, 3)) * (scale * 10.0 ** rng.uniform(-12, -3, n) * (rng.random(n) > 0.2))[:, None]
    c = a + s * (b - a) + off_line
    v = np.stack([a, b, c], 1).reshape(-1, 3).astype(np.float32)
    t = np.arange(3 * n, dtype=np.int64).reshape(-1, 3)
    finite = np.all(np.isfinite(v), axis=1).reshape(-1, 3).all(axis=1)
    v[~np.isfinite(v)] = 0
    got, want = usable_triangles(v, t)[finite], full_rule(v, t)[finite]
    assert np.array_equal(got, want), f"{np.count_nonzero(got != want)} of {finite.sum()} differ"
    # Both outcomes occur, so the comparison is not vacuous.
    assert 0.05 < want.mean() < 0.95, want.mean()
