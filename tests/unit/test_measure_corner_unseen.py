"""An adjacent edge seen only away from its corner gives no corner (edges.py _reaches_corner).

The stepped block's e1 from directly above the riser (truth run, setting 1, part 1023): the
riser (x = 150) is seen edge-on, so e1's adjacent edge e2 is a 1-px dark sliver between the
upper and the lower top faces (one shade) along most of its length, and a silhouette against
the floor only near its ends. The step fitted to the sliver had no edge response next to
e1's far corner and put that corner 1.8 px (0.23 mm) beyond the true one, with an endpoint sd
of 0.006 px. The corner is now refused there and the extent model (a right angle in the
image) gives the endpoint."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controller.cli.run import _part_spread
from controller.measure.engine import plan_targets
from controller.measure.edges import measure_edges
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config
from planner.mesh import mesh_from_recipe
from sim.render import render
from sim.sim_cell import PartSupply

ROOT = Path(__file__).resolve().parents[2]
RECIPE = ROOT / "config/recipes/stepped_block.yaml"
# the planned pose of the certified plan's setting 1 (focus counts 1083, f/8) and the pose the
# simulated arm reached (random + per-pose systematic error) for the outlier look
PLANNED = np.array([[1.0, 0.0, 0.0, -150.0], [0.0, -1.0, 0.0, 100.0], [0.0, 0.0, -1.0, 762.748523],
                    [0.0, 0.0, 0.0, 1.0]])
REACHED = np.array([[0.99999999845, 0.000042142852, 0.000036399034, -150.016443253463],
                    [0.000042139388, -0.999999994586, 0.000095144119, 99.804983552509],
                    [0.000036403044, -0.000095142585, -0.999999994811, 762.769545288909],
                    [0.0, 0.0, 0.0, 1.0]])


@pytest.mark.skipif(not RECIPE.exists(), reason="example recipe not present")
def test_edge_on_riser_gives_no_corner_at_e1s_far_end():
    r = load_recipe(RECIPE)
    m = mesh_from_recipe(r)
    ents = {e.name: (e.a, e.b, e.nominal_mm, e.tolerance_mm) for e in r.entities}
    sup = PartSupply(np.asarray(m.mesh.vertices), np.asarray(m.mesh.faces), ents, seed=r.planner.seed,
                     **_part_spread(r, None))
    D = float(load_cell_config(ROOT / "config/cells/sim.yaml").lens.calibration.distance_from_counts(1083))
    res = render(sup.scene(1023), r.camera, REACHED, focus_distance_mm=D, f_number=8.0, exposure_us=2000.0,
                 rng=np.random.default_rng(3))
    f = r.camera.focal_length_mm
    K = r.camera.intrinsics(f * D / (D - f))
    tgs = plan_targets([(e.name, np.asarray(e.a, float), np.asarray(e.b, float)) for e in r.entities],
                       ["e1"], PLANNED, K, res.image.shape, part=m)
    out = measure_edges(res.image, tgs, K, PLANNED)["e1"]
    assert out.ok, out.reason
    q = out.quality
    truth = res.truth["entities"]["e1"]
    # the far corner: its adjacent edge has no response next to it, so the extent model is used
    assert q["endpoint_method"] == ["corner", "extent"]
    assert np.hypot(*np.subtract(q["p2_px"], truth["p2_px"])) < 0.3, (q["p2_px"], truth["p2_px"])
    assert np.hypot(*np.subtract(q["p1_px"], truth["p1_px"])) < 0.1
    assert out.length_px == pytest.approx(truth["length_px"], abs=0.3)
