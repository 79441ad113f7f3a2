"""An adjacent edge whose fit is not one step gives no corner (edges._corner_candidates,
MeasureOptions.max_corner_rms_ratio; issue 13).

The certified truth run of the stepped block (seed-13 plan) accepted part 1153's e1 at
+0.0685 mm (26 robust sd) with a stated length sd 4x the certified repeat sd. The frame was
reproduced by replaying the run's robot stream (its recorded readings standing in for the
measurement up to the part): from directly above the riser, e1's far corner is found on a
77-px stretch of e2, and on this part (e1 0.30 mm long, the riser leaning) the riser's
front edge e6 runs beside e2 there, within 2 px of it. In 5 of 14 noise draws of that frame the
stretch's fit mixed the two edges (residual 6-10 DN against 1.3-1.5 on the other lines, the
line up to 5.5 deg off), and the corner moved -2.0 to +0.5 px along e1 (-0.26 to +0.068 mm)
with stated sds of 0.03-0.07 px. The corner from such a line now has its covariance scaled by
the squared residual ratio (lines.misfit_inflation): it states 0.2-0.34 px, or
fails the 0.3-px precision check (the run's reading, seed 13 here)."""
from __future__ import annotations

import numpy as np
import pytest

from controller.measure.edges import MeasureOptions, measure_edges
from sim.render import render
from stepped_scene import stepped_scene

# the seed-13 plan's setting 2 (e1, e5; focus counts 1083, f/8) as planned, to the last bit as the
# engine forms it from the plan's base_T_tcp and the cell's frames (the fit of the two-edge
# stretch is a toss-up: with the rounding-free matrix this frame's draws fit other ways), and the
# pose the arm reached there on part 1153's first look in the certified truth run (replayed)
PLANNED = np.array([[1.0, -1.1102230246251565e-16, 1.239771885212933e-16, -150.0],
                    [-1.1102230246251565e-16, -1.0, -1.376423292246335e-32, 100.0],
                    [1.239771885212933e-16, 0.0, -1.0, 762.748523], [0.0, 0.0, 0.0, 1.0]])
REACHED_1153 = np.array([
    [0.9999999984327854, 4.520536142522666e-05, -3.302884173950501e-05, -149.94972753714467],
    [4.52073429606088e-05, -0.9999999971783995, 5.999580973774518e-05, 99.84094544737007],
    [-3.3026129514076166e-05, -5.999730278987927e-05, -0.9999999976547992, 762.7558529344999],
    [0.0, 0.0, 0.0, 1.0]])
GROSS_SEEDS = (5, 13)         # noise draws whose corner was 2.05 px short / 0.50 px long before


@pytest.fixture(scope="module")
def frames():
    r, sup, D, K, tgs = stepped_scene(1083, ["e1", "e5"], PLANNED, seed=13)
    out = {}
    for seed in GROSS_SEEDS:
        res = render(sup.scene(1153), r.camera, REACHED_1153, focus_distance_mm=D, f_number=8.0, exposure_us=2000.0,
                     rng=np.random.default_rng(seed))
        out[seed] = res
    return tgs, K, out


@pytest.mark.parametrize("seed", GROSS_SEEDS)
def test_e1_far_corner_from_a_stretch_of_two_edges_states_its_uncertainty(frames, seed):
    tgs, K, res = frames
    out = measure_edges(res[seed].image, tgs, K, PLANNED)["e1"]
    q, truth = out.quality, res[seed].truth["entities"]["e1"]
    assert q["corner_misfit"] == [0, 1]
    err = abs(float(np.hypot(*np.subtract(q["p2_px"], q["p1_px"]))) - truth["length_px"])
    assert err > 0.4                              # the corner is still off: what changes is what is stated
    if out.ok:
        # an sd the decision's imprecise-reading guard refuses (certified e1 repeat sd ~0.02 px),
        # within 10x of the error (it was 30-50x short)
        assert q["length_sd_px"] > 0.1 and q["length_sd_px"] > err / 10
    else:
        assert "corner uncertain" in out.reason


def test_without_the_inflation_the_gross_corner_states_a_small_sd(frames):
    """The same frames with the check off (a ratio no fit exceeds): the gross corners of the
    truth run, with stated sds far below their errors."""
    tgs, K, res = frames
    loose = MeasureOptions(max_corner_rms_ratio=1e9)
    for seed in GROSS_SEEDS:
        out = measure_edges(res[seed].image, tgs, K, PLANNED, options=loose)["e1"]
        truth = res[seed].truth["entities"]["e1"]
        err = out.length_px - truth["length_px"]
        assert out.ok and out.quality["endpoint_method"] == ["corner", "corner"]
        assert abs(err) > 0.4
        assert out.quality["length_sd_px"] < abs(err) / 5
