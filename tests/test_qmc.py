"""The Owen-scrambled Sobol sampler (addon/kernels/sampling/patterns.py, sobol.py): its net properties, which make it
worth having, and its uniformity and independence across pixels and blocks, which keep the renderer unbiased.

Exact properties are checked exactly; statistical ones with tolerances from the estimator's own standard
error (5 sigma) or a chi-square test at p = 1e-4, as in Mitsuba's sampler tests."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from addon.kernels.runtime import init_warp
from addon.kernels.sampling.patterns import pixel_seed, sobol_block
from addon.kernels.sampling.sobol import sobol_matrices, sobol_table_array
from tests.chi2 import chi2_sf

init_warp()


@wp.kernel
def _points(tables: wp.array(dtype=wp.uint32), seed: int, pixels: int, first: int, samples: int, block: int,
            out: wp.array(dtype=wp.vec4)):
    t = wp.tid()
    pixel = t // samples
    s = t % samples
    out[t] = sobol_block(tables, first + s, pixel_seed(seed, pixel), block)


def points(seed=0, pixels=1, first=0, samples=256, block=0) -> np.ndarray:
    """(pixels, samples, 4) points of one block."""
    out = wp.zeros(pixels * samples, dtype=wp.vec4, device="cpu")
    wp.launch(_points, pixels * samples, inputs=[sobol_table_array("cpu"), seed, pixels, first, samples, block, out],
              device="cpu")
    return out.numpy().reshape(pixels, samples, 4).astype(np.float64)


def test_generator_matrices_are_invertible():
    """Each Sobol dimension is a bijection of 32-bit indices: its generator matrix (columns v[d][k]) has full
    rank over GF(2), the condition for every dimension to be a (0, 1)-sequence."""
    for d, v in enumerate(sobol_matrices()):
        bits = np.array([[(int(x) >> (31 - r)) & 1 for x in v] for r in range(32)], np.uint8)
        # Upper triangular with a unit diagonal (column k's top set bit is bit k), hence invertible.
        assert np.all(np.diag(bits) == 1) and not np.any(np.tril(bits, -1)), d


@pytest.mark.parametrize("first", [0, 256, 768])
def test_each_dimension_is_stratified(first):
    """Every aligned power-of-two run of samples puts exactly one point in each 1/N interval of each
    dimension (Owen scrambling and index shuffling keep it)."""
    n = 256
    for block in (0, 3):
        p = points(seed=7, pixels=5, first=first, samples=n, block=block)
        cells = np.floor(p * n).astype(int)
        for pix in range(5):
            for d in range(4):
                assert np.array_equal(np.sort(cells[pix, :, d]), np.arange(n)), (block, pix, d)


@pytest.mark.parametrize("m", [4, 7, 10])
def test_first_two_dimensions_form_a_0_m_2_net(m):
    """Dimensions 0 and 1 of 2^m samples: one point in each of the 2^m cells of every 2^a x 2^(m-a) grid."""
    n = 1 << m
    p = points(seed=3, pixels=3, samples=n, block=1)
    for pix in range(3):
        for a in range(m + 1):
            ix = np.floor(p[pix, :, 0] * (1 << a)).astype(int)
            iy = np.floor(p[pix, :, 1] * (1 << (m - a))).astype(int)
            assert len(set(zip(ix.tolist(), iy.tolist()))) == n, (pix, a)


def test_uniform_across_pixels():
    """Sample 0 of 20,000 pixels: each coordinate's histogram passes a chi-square test of uniformity."""
    p = points(seed=11, pixels=20000, samples=1, block=2)[:, 0, :]
    for d in range(4):
        counts = np.histogram(p[:, d], bins=32, range=(0, 1))[0]
        expected = len(p) / 32
        assert chi2_sf(float(np.sum((counts - expected) ** 2 / expected)), 31) > 1e-4, d


def test_blocks_and_pixels_are_uncorrelated():
    """The same sample of two blocks, and of neighbouring pixels, is uncorrelated: correlation within 5
    standard errors (1 / sqrt(n)) of 0."""
    n = 20000
    a = points(seed=5, pixels=n, samples=1, block=0)[:, 0, :]
    b = points(seed=5, pixels=n, samples=1, block=1)[:, 0, :]
    for d in range(4):
        assert abs(np.corrcoef(a[:, d], b[:, d])[0, 1]) < 5 / np.sqrt(n)
        assert abs(np.corrcoef(a[:-1, d], a[1:, d])[0, 1]) < 5 / np.sqrt(n)
    many = points(seed=5, pixels=64, samples=256, block=4)
    for d in range(4):
        correlation = np.corrcoef(many[:, :, d].reshape(-1), many[:, :, (d + 1) % 4].reshape(-1))[0, 1]
        assert abs(correlation) < 5 / np.sqrt(many[:, :, 0].size)


def test_integrates_a_smooth_function_faster_than_random():
    """What the sampler is for: the error of a 256-sample estimate of a smooth 2D integral is far below that of
    independent samples (Owen-scrambled nets: O(N^-1.5) RMS against N^-0.5)."""
    def f(x, y):
        return np.exp(-((x - 0.3) ** 2 + (y - 0.6) ** 2) * 4.0)

    # Separable: the exact integral is a product of two 1D integrals, here by Gauss-Legendre to 1e-15.
    g, w = np.polynomial.legendre.leggauss(64)
    g, w = 0.5 * (g + 1), 0.5 * w
    exact = float(np.sum(w * np.exp(-4 * (g - 0.3) ** 2)) * np.sum(w * np.exp(-4 * (g - 0.6) ** 2)))
    p = points(seed=1, pixels=200, samples=256, block=0)
    qmc = f(p[:, :, 0], p[:, :, 1]).mean(axis=1)
    rng = np.random.default_rng(0)
    u = rng.random((200, 256, 2))
    mc = f(u[..., 0], u[..., 1]).mean(axis=1)
    rms_qmc = np.sqrt(np.mean((qmc - exact) ** 2))
    rms_mc = np.sqrt(np.mean((mc - exact) ** 2))
    assert abs(qmc.mean() - exact) < 5 * qmc.std() / np.sqrt(len(qmc))  # unbiased
    assert rms_qmc < rms_mc / 10, (rms_qmc, rms_mc)
