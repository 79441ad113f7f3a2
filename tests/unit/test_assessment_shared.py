"""planner/assessment.py computes the edge contrast once per chunk of candidates for its two uses
(the contrast margin and the edge noise model's sd), with the answers of the two separate calls."""
import numpy as np

from controller.recipe import load_recipe
from planner import assessment, contrast
from planner.geometry import cam_T_world_look_at
from planner.mesh import mesh_from_recipe


def test_contrast_once_per_chunk_same_answers(monkeypatch):
    recipe = load_recipe("config/recipes/pocket_block.yaml")      # min_edge_contrast > 0 and edge noise
    assert recipe.requirements.min_edge_contrast > 0 and recipe.planner.measurement_noise.model == "edge"
    part = mesh_from_recipe(recipe)
    rng = np.random.default_rng(3)
    d = rng.normal(size=(40, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.3
    eye = 350.0 * d / np.linalg.norm(d, axis=1, keepdims=True)
    T = cam_T_world_look_at(eye, np.zeros((40, 3)), (0.0, 0.0, 1.0))
    A, B = recipe.endpoints
    want_margin = contrast.contrast_margin(T, A, B, part, recipe.requirements.min_edge_contrast)
    want_sigma = assessment.edge_sigma(T, recipe, part)
    calls = []
    real = contrast.edge_contrast_range
    monkeypatch.setattr(contrast, "edge_contrast_range", lambda *a, **k: calls.append(1) or real(*a, **k))
    asm = assessment.assess(T, recipe, chunk=16)
    assert len(calls) == 3                                     # 40 poses in chunks of 16: once per chunk
    assert np.array_equal(asm.margins[:, :, 4], want_margin)
    calls.clear()
    one = assessment.assess(T, recipe)                         # one chunk: its errors keep the sd
    assert len(calls) == 1
    assert np.array_equal(one.errors.extra["sigma_px"], want_sigma)
    assert np.array_equal(one.probability, asm.probability)
    assert (want_margin < 0).any() and (want_margin > 0).any()  # both sides of the constraint met
