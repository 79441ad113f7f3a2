"""The joint step-model fit must move the line from a start 0.3 px off even when the edge
is far sharper than a pixel (the model's blur derivative ~0 there): the Levenberg-Marquardt
loop once stalled at its start values on such edges (rendered stepped block, e5 at a
displaced pose: 0.26 px endpoint error reported with a 0.005 px sd)."""
from __future__ import annotations

import numpy as np
import pytest

from controller.measure.fit import fit_edge


def sharp_edge_image(x0, slope, H=400, W=120, lo=20.0, hi=160.0, noise=1.0, seed=0):
    """Exact coverage (in x) of the half-plane x > x0 + slope*y, y averaged over 200 rows
    per pixel: a step sharper than any blur."""
    ys = (np.arange(H)[:, None] + (np.arange(200)[None, :] + 0.5) / 200 - 0.5)     # (H, 200)
    edge = x0 + slope * ys                                                        # (H, 200)
    xs = np.arange(W)[None, :, None]
    cover = np.clip(xs + 0.5 - edge[:, None, :], 0.0, 1.0).mean(axis=2)           # (H, W)
    img = lo + (hi - lo) * cover
    return img + np.random.default_rng(seed).normal(0, noise, img.shape)


@pytest.mark.parametrize("x0", [60.0, 60.05, 60.1, 60.2])
@pytest.mark.parametrize("offset", [0.3, -0.3])
def test_fit_moves_a_sharp_edge_from_an_offset_start(x0, offset):
    # before the fix, the start 0.3 px to the left stayed put (errors 0.12-0.49 px)
    slope = 0.0002                               # near-vertical: the pure-box footprint branch
    img = sharp_edge_image(x0, slope)
    th = float(np.arctan2(-slope, 1.0))          # normal (1, -slope)/|.|: x - slope*y = x0
    rho = x0 / np.hypot(1.0, slope)
    f = fit_edge(img, th, rho + offset, 20.0, 380.0, half_width=3.05, init_sigma=0.05,
                 init_levels=(20.0, 140.0))
    assert f.ok
    for y in (20.0, 380.0):                      # the fitted line at both ends of the stretch
        x_fit = (f.params[1] - np.sin(f.params[0]) * y) / np.cos(f.params[0])
        assert abs(x_fit - (x0 + slope * y)) < 0.02, (y, x_fit, x0 + slope * y)


def test_band_pixels_with_a_far_end_allocates_only_the_image():
    """A line end far outside the image (a corner found where two nearly parallel edges
    cross) used to size the column walk by t0..t1: a 200-part truth run died with
    "Unable to allocate 342 GiB" in the measure step. The band is the same as with the
    ends at the image border, for a near-horizontal and a near-vertical line."""
    import numpy as np

    from controller.measure.fit import band_pixels
    shape = (120, 160)
    for theta in (1.5, 0.07):                      # normal near y (walks columns), near x (rows)
        near = band_pixels(theta, 60.0, -400.0, 400.0, 3.0, shape)
        far = band_pixels(theta, 60.0, -4e10, 4e10, 3.0, shape)
        assert near[0].size > 100
        assert np.array_equal(near[0], far[0]) and np.array_equal(near[1], far[1])
