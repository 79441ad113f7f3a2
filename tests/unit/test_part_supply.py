"""The simulated part supply (issue 13): per-entity deviations from the recipe's process spread,
independent between entities, realised on the rendered mesh; an optional common scale."""
import numpy as np
import pytest

from sim.sim_cell import PartSupply

V = np.array([[0, 0, 0], [200, 0, 0], [200, 150, 0], [0, 150, 0],
              [0, 0, 100], [200, 0, 100], [200, 150, 100], [0, 150, 100]], float)
F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
              [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
ENTS = {"top_front": ((0, 0, 100), (200, 0, 100), 200.0, 0.5),
        "top_left": ((0, 0, 100), (0, 150, 100), 150.0, 0.5),
        "side_height": ((200, 0, 0), (200, 0, 100), 100.0, 0.3)}
SD = {"top_front": 0.2, "top_left": 0.1, "side_height": 0.05}


def test_per_entity_deviations_have_the_process_sd_and_are_independent():
    sup = PartSupply(V, F, ENTS, seed=3, scale_sd=0.0, entity_sd=SD)
    ids = range(1000, 4000)
    dev = np.array([[sup.true_lengths(i)[n] - ENTS[n][2] for n in ENTS] for i in ids])
    np.testing.assert_allclose(dev.std(axis=0), [SD[n] for n in ENTS], rtol=0.06)
    C = np.corrcoef(dev.T)
    assert np.max(np.abs(C[np.triu_indices(3, 1)])) < 0.06
    # the truth is the rendered geometry: the scene's entity endpoints give the same lengths
    sc = sup.scene(1234)
    for n, (a, b) in sc.entities.items():
        assert np.linalg.norm(np.subtract(b, a)) == pytest.approx(sup.true_lengths(1234)[n], abs=1e-12)
        # endpoints are vertices of the displaced mesh
        assert min(np.linalg.norm(sc.vertices - a, axis=1)) < 1e-12
    assert sup.conforms(1234) == {n: abs(sup.true_lengths(1234)[n] - ENTS[n][2]) <= ENTS[n][3] for n in ENTS}
    assert sup.true_lengths(1234) == sup.true_lengths(1234)           # reproducible per part id


def test_common_scale_alone_moves_every_entity_together():
    sup = PartSupply(V, F, ENTS, seed=3, scale_sd=0.001)
    dev = np.array([[sup.true_lengths(i)[n] / ENTS[n][2] - 1 for n in ENTS] for i in range(500)])
    np.testing.assert_allclose(dev[:, 0], dev[:, 1], atol=1e-12)
    assert dev[:, 0].std() == pytest.approx(0.001, rel=0.1)


def test_bad_spread_is_refused():
    with pytest.raises(ValueError, match="entity_sd"):
        PartSupply(V, F, ENTS, entity_sd={"nope": 0.1})
    with pytest.raises(ValueError, match="entity_sd"):
        PartSupply(V, F, ENTS, entity_sd={"top_left": -0.1})


def test_sim_arm_error_has_a_per_pose_systematic_part():
    """The same commanded pose: the systematic part repeats, the repeatability does not; another
    pose gets another systematic error; the cell config's defaults are UR5e-class."""
    from dataclasses import replace

    from sim.pose_error import PoseErrorModel, perturb_pose
    m = replace(PoseErrorModel.from_sd(0.01, 3.3e-5), systematic_translation_var=(0.049 ** 2,) * 3,
                systematic_rotation_var=(9.4e-5 ** 2,) * 3, systematic_seed=4)
    T = np.eye(4)
    T[:3, 3] = [300.0, -200.0, 400.0]
    T2 = T.copy()
    T2[0, 3] += 50.0
    rng = np.random.default_rng(0)
    d = np.array([perturb_pose(T, m, rng)[1] for _ in range(4000)])
    sys_ = m.systematic(T)
    np.testing.assert_allclose(d.mean(axis=0), sys_, atol=4 * 0.01 / np.sqrt(4000) + 1e-12 + 4 * 3.3e-5 / 60)
    np.testing.assert_allclose(d[:, :3].std(axis=0), 0.01, rtol=0.06)       # the random part only
    assert np.all(m.systematic(T) == m.systematic(T.copy()))
    assert np.linalg.norm(m.systematic(T2)[:3] - sys_[:3]) > 1e-3
    S = np.array([m.systematic(np.array([[1, 0, 0, x], [0, 1, 0, 0], [0, 0, 1, 400.0], [0, 0, 0, 1]]))
                  for x in np.linspace(0, 500, 2000)])
    np.testing.assert_allclose(S[:, :3].std(axis=0), 0.049, rtol=0.08)


def test_sim_cell_config_gives_the_sim_arm_both_parts():
    from pathlib import Path

    from drivers.cell_config import load_cell_config
    from sim.backends import _pose_error
    cfg = load_cell_config(Path(__file__).resolve().parents[2] / "config" / "cells" / "sim.yaml")
    m = _pose_error(cfg.robot_error)
    assert m.sd[0] == pytest.approx(0.01) and m.systematic_translation_var[0] == pytest.approx(0.049 ** 2)
