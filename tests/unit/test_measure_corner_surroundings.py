"""Corners from adjacent edges whose surroundings change along them (corners.py
_same_surroundings, lines.py response_near).

The stepped block's e1 from directly above the riser (truth run, certified plan's setting 1):
the riser (x = 150) is seen edge-on, so beside e1's adjacent edge e2 is the floor (a
silhouette, ~118 DN) for the first ~84 px from e1's far corner and then the lower top face
(one shade with the top face, the riser a 1-px dark sliver between them). The line fitted to
all of e2 tilted and put the far corner 1.8 px beyond the true one (part 1023: +0.23 mm) or
1.1 px short of it (part 1027: -0.14 mm), with endpoint sds of 0.006-0.02 px. The candidate
adjacent edge now ends where the surfaces beside it change."""
from __future__ import annotations

import numpy as np
import pytest

from controller.measure.edges import measure_edges
from controller.measure.lines import Line, response_near
from sim.render import render
from stepped_scene import stepped_scene

# the planned pose of the certified plan's setting 1 (focus counts 1083, f/8), and poses the
# simulated arm reached there (random + per-pose systematic error) for two outlier looks
PLANNED = np.array([[1.0, 0.0, 0.0, -150.0], [0.0, -1.0, 0.0, 100.0], [0.0, 0.0, -1.0, 762.748523],
                    [0.0, 0.0, 0.0, 1.0]])
REACHED = {
    1023: [[0.99999999845, 0.000042142852, 0.000036399034, -150.016443253463],
           [0.000042139388, -0.999999994586, 0.000095144119, 99.804983552509],
           [0.000036403044, -0.000095142585, -0.999999994811, 762.769545288909]],
    1027: [[0.99999999907, 0.000016984031, 0.000039645657, -150.000601975763],
           [0.000016979721, -0.999999993947, 0.00010871072, 99.808277283296],
           [0.000039647503, -0.000108710047, -0.999999993305, 762.759296990887]],
}


@pytest.fixture(scope="module")
def stepped():
    return stepped_scene(1083, ["e1"], PLANNED)


def test_adjacent_edge_ends_where_the_floor_beside_it_gives_way_to_the_lower_face(stepped):
    _, _, _, _, tgs = stepped
    (far,) = tgs[0].corners2_px               # e2 from e1's far corner (1223.5, 1799.5)
    # beside it the floor up to the lower face's front edge (y 1714.9), then the lower face
    assert 1714.9 < far[1] < 1799.5 - 10.0
    assert abs(far[0] - 1223.5) < 0.01
    (near,) = tgs[0].corners1_px              # at e1's near end: the floor beside all of it
    assert near[1] == pytest.approx(247.45, abs=0.5)


@pytest.mark.parametrize("part_id", sorted(REACHED))
def test_far_corner_of_e1_next_to_an_edge_on_riser(stepped, part_id):
    r, sup, D, K, tgs = stepped
    T = np.vstack([np.asarray(REACHED[part_id]), [0.0, 0.0, 0.0, 1.0]])
    res = render(sup.scene(part_id), r.camera, T, focus_distance_mm=D, f_number=8.0, exposure_us=2000.0,
                 rng=np.random.default_rng(3))
    out = measure_edges(res.image, tgs, K, PLANNED)["e1"]
    assert out.ok, out.reason
    q, truth = out.quality, res.truth["entities"]["e1"]
    assert q["endpoint_method"] == ["corner", "corner"]
    assert np.hypot(*np.subtract(q["p2_px"], truth["p2_px"])) < 0.1, (q["p2_px"], truth["p2_px"])
    assert np.hypot(*np.subtract(q["p1_px"], truth["p1_px"])) < 0.1
    assert out.length_px == pytest.approx(truth["length_px"], abs=0.1)


def test_no_corner_from_an_adjacent_edge_with_no_response_next_to_it():
    from controller.measure.fit import EdgeFit

    def fit(th, rho):
        return EdgeFit(params=np.array([th, rho, 10.0, 100.0, 0.5]), cov=np.eye(5) * 1e-6, rms=1.0,
                       n_pixels=100, n_rejected=0, iterations=1, ok=True, message="")
    ent = fit(-np.pi / 2, -100.0)                 # the line y = 100
    adj = Line(np.array([50.0, 100.0]), np.array([50.0, 400.0]), fit=fit(0.0, 50.0))   # x = 50
    adj.t_frame = (0.0, 50.0)
    ts = np.linspace(105.0, 395.0, 30)            # arc positions along x = 50 are y
    strong = ts > 160.0                           # seen only from y = 160 on
    adj.stations = (ts, strong)
    assert not response_near(adj, ent, 0.5)
    adj.stations = (ts, ts < 340.0)               # seen next to the corner, not at the far end
    assert response_near(adj, ent, 0.5)
