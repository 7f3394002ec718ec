"""One χ² goodness-of-fit harness for every direction sampler (after Mitsuba 3's ``ChiSquareTest``).

Directions are binned on the sphere in equal-solid-angle cells (cos θ by φ, an odd number of φ cells so that no
symmetry of the sampler hides in the grid); the expected count of each cell is the pdf integrated over it by a
midpoint rule on a sub-grid, refined where an edge of the pdf's support crosses the cell; cells expecting fewer than
5 samples are pooled; the p-value of Pearson's statistic is compared with a significance level corrected for the
number of tests (Šidák).
"""

from __future__ import annotations

import math

import numpy as np

SIGNIFICANCE = 0.01


def chi2_sf(x: float, dof: int) -> float:
    """P(X > x) for X ~ χ²(dof): the regularized upper incomplete gamma Q(dof/2, x/2) (series or continued
    fraction, Numerical Recipes §6.2)."""
    a, z = 0.5 * dof, 0.5 * x
    if z <= 0:
        return 1.0
    gln = math.lgamma(a)
    if z < a + 1:
        term = total = 1.0 / a
        ap = a
        for _ in range(10000):
            ap += 1
            term *= z / ap
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return max(0.0, 1.0 - total * math.exp(-z + a * math.log(z) - gln))
    b = z + 1 - a
    c = 1e300
    d = 1 / b
    h = d
    for i in range(1, 10000):
        an = -i * (i - a)
        b += 2
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1 / d
        delta = d * c
        h *= delta
        if abs(delta - 1) < 1e-15:
            break
    return math.exp(-z + a * math.log(z) - gln) * h


def sphere_cells(res_theta: int, res_phi: int, sub: int, cells: np.ndarray | None = None):
    """Quadrature directions in ``cells`` (default: all), ``sub`` x ``sub`` midpoints per cell, with the cell
    of each and the solid angle each stands for. Cells are equal in cos θ and φ, so equal in solid angle."""
    if cells is None:
        cells = np.arange(res_theta * res_phi)
    cells = np.asarray(cells)
    k = (np.arange(sub) + 0.5) / sub
    it, ip = cells // res_phi, cells % res_phi
    cos_t = 1 - 2 * (it[:, None] + k[None, :]) / res_theta  # (C, sub)
    phi = 2 * np.pi * (ip[:, None] + k[None, :]) / res_phi
    c = np.repeat(cos_t[:, :, None], sub, axis=2)
    p = np.repeat(phi[:, None, :], sub, axis=1)
    s = np.sqrt(np.maximum(0, 1 - c * c))
    dirs = np.stack([s * np.cos(p), s * np.sin(p), c], -1).reshape(-1, 3)
    cell = np.repeat(cells, sub * sub)
    return dirs, cell, 4 * np.pi / (res_theta * res_phi * sub * sub)


def grow(mask: np.ndarray) -> np.ndarray:
    """A (θ, φ) cell mask grown by one cell in every direction, diagonals included; φ wraps around."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    return out | np.roll(out, 1, axis=1) | np.roll(out, -1, axis=1)


def integrate_pdf(pdf_of, res_theta: int, res_phi: int, sub: int = 8, fine: int = 128) -> np.ndarray:
    """Integral of a direction pdf over each cell: a ``sub`` x ``sub`` midpoint rule, redone with ``fine`` x
    ``fine`` points in the cells along the edges of the pdf's support, so that edges cost accuracy nowhere.
    ``pdf_of(dirs)`` evaluates the pdf."""
    n_cells = res_theta * res_phi
    dirs, cell, w = sphere_cells(res_theta, res_phi, sub)
    pdf = pdf_of(dirs)
    integral = np.bincount(cell, weights=pdf * w, minlength=n_cells)
    nonzero = np.bincount(cell, weights=(pdf > 0).astype(float), minlength=n_cells).reshape(res_theta, res_phi)
    # An edge of the support can cross a cell between its coarse points: it may show none of them inside (an
    # edge or corner poking in) or all of them (an edge clipping a corner off). So every cell within one cell
    # (diagonals included, φ wrapping around) of one whose coarse points are not all inside is refined, unless
    # it has no support nearby at all: the band along every edge of a convex support.
    touched = nonzero > 0
    partial = nonzero < sub * sub
    near, band = grow(touched), grow(partial)
    mixed = np.flatnonzero((near & band).reshape(-1))
    if len(mixed):
        dirs, cell, w = sphere_cells(res_theta, res_phi, fine, mixed)
        integral[mixed] = np.bincount(cell, weights=pdf_of(dirs) * w, minlength=n_cells)[mixed]
    return integral


def direction_cells(d: np.ndarray, res_theta: int, res_phi: int) -> np.ndarray:
    """The cell of each unit direction (same grid as ``sphere_cells``)."""
    cos_t = np.clip(d[:, 2], -1, 1)
    it = np.minimum(((1 - cos_t) / 2 * res_theta).astype(int), res_theta - 1)
    phi = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * np.pi)
    ip = np.minimum((phi / (2 * np.pi) * res_phi).astype(int), res_phi - 1)
    return it * res_phi + ip


def chi2_test(observed: np.ndarray, expected: np.ndarray, num_tests: int = 1) -> tuple[bool, float, str]:
    """Pearson's χ² of ``observed`` against ``expected`` counts (pooling cells that expect fewer than 5).
    Returns (passed, p-value, description)."""
    observed = np.asarray(observed, np.float64)
    expected = np.asarray(expected, np.float64)
    order = np.argsort(expected)
    obs, exp = observed[order], expected[order]
    small = exp < 5
    pooled_obs, pooled_exp = obs[small].sum(), exp[small].sum()
    if small.any() and (pooled_exp > 0 or pooled_obs > 0):
        obs = np.append(obs[~small], pooled_obs)
        exp = np.append(exp[~small], pooled_exp)
    else:
        obs, exp = obs[~small], exp[~small]
    if np.any((exp == 0) & (obs > 0)):
        return False, 0.0, "samples fell where the pdf is zero"
    keep = exp > 0
    stat = float((((obs - exp) ** 2)[keep] / exp[keep]).sum())
    dof = int(keep.sum()) - 1
    p = chi2_sf(stat, dof)
    alpha = 1 - (1 - SIGNIFICANCE) ** (1 / num_tests)
    return p > alpha, p, f"χ² = {stat:.1f}, dof = {dof}, p = {p:.3g}, α = {alpha:.3g}"

