# Block with a rectangular pocket (like seed 000 Fig. 3), decimetre scale: 400 x 300 x 200 mm,
# pocket 200 x 150 mm and 100 mm deep, opening on top (z = 200). The pocket floor edges are
# hidden behind the rim from low viewing angles and visible from above.
# Camera: 5 MP machine-vision sensor (2448 x 2048 px of 3.45 um, 8.4 x 7.1 mm, e.g. Sony
# IMX264) behind a 16 mm C-mount lens: from a robot-reachable 600-800 mm stand-off the
# field of view (about 300-370 mm by 250-310 mm) holds the pocket and a pixel covers
# 0.13-0.17 mm, well under the 1 mm minimum feature.
# Robot error: UR5e-class. ISO 9283 repeatability +-0.03 mm at the TCP, plus hand-eye and
# fixture uncertainty: sigma 0.05 mm per axis (0.0025 mm^2) and 0.1 mrad per axis (1e-8 rad^2).
# (seed 001's 0.003 rad^2 is a stress case, not a shop-floor robot.)
# Edge contrast: under the camera's head-light the top face and a pocket wall (or the floor
# seen past the rim) shade alike from many views (rim_back at ~5 DN), and the edge cannot be
# measured there; min_edge_contrast 0.05 (radiance, ~8 DN at f/8 and 2 ms) with one step
# along each edge (planner/contrast.py) keeps the plan off such views.
name: pocket_block
description: pocket block, pocket and rim edges
part: {mesh: ../parts/pocket_block.stl}
entities:
  - {name: floor_front, endpoints: [[100, 75, 100], [300, 75, 100]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: floor_left, endpoints: [[100, 75, 100], [100, 225, 100]], nominal_mm: 150.0, tolerance_mm: 0.5}
  - {name: floor_back, endpoints: [[100, 225, 100], [300, 225, 100]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: floor_right, endpoints: [[300, 75, 100], [300, 225, 100]], nominal_mm: 150.0, tolerance_mm: 0.5}
  - {name: pocket_depth, endpoints: [[100, 75, 100], [100, 75, 200]], nominal_mm: 100.0, tolerance_mm: 0.3}
  - {name: rim_back, endpoints: [[100, 225, 200], [300, 225, 200]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: rim_front, endpoints: [[100, 75, 200], [300, 75, 200]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: top_front, endpoints: [[0, 0, 200], [400, 0, 200]], nominal_mm: 400.0, tolerance_mm: 0.8}
  - {name: top_left, endpoints: [[0, 0, 200], [0, 300, 200]], nominal_mm: 300.0, tolerance_mm: 0.8}
  - {name: height, endpoints: [[0, 0, 0], [0, 0, 200]], nominal_mm: 200.0, tolerance_mm: 0.5}
requirements: {probability_threshold: 0.95, capability: 0.25, process_relative_sd: 0.001, min_feature_mm: 1.0, min_edge_contrast: 0.05}
camera: {pixel_pitch_mm: [0.00345, 0.00345], width_px: 2448, height_px: 2048, focal_length_mm: 16, f_number: 8}
robot_error: {translation_var_mm2: [0.0025, 0.0025, 0.0025], rotation_var_rad2: [1.0e-8, 1.0e-8, 1.0e-8]}
# Planning basis: the tolerance (requirements.basis default): U95 <= tolerance_mm / 4 per entity.
# Edge localisation: the edge model (Cramer-Rao bound of the corner fit x viper's fitter efficiency,
# planner/error_model/measurement_noise.py) plus floor_px per endpoint coordinate. The calibrated floor
# is 0.08 px: 1.25 x the largest localisation error beyond the bound that viper's edge fit makes on
# rendered frames of the sim cell at the committed plans' settings (benchmarks/localisation_floor.py,
# benchmarks/data/localisation_floor.json, 2026-12-25: 0.4-30x the bound, at most 0.061 px, mostly a
# bias at foreshortened edges and acute corners, which the bound does not model; reproduced by
# tests/unit/test_localisation_floor.py). A gauge study's certified figures replace it.
# This recipe keeps 0.1 px (1.6 x the largest): at 0.08 the default cover, which chooses settings
# without the part_form term, takes 6 settings instead of 7, and with part_form pocket_depth's U95
# exceeds tolerance/4 (TUR 3.85; predicted false rejects 5.8 % against 5.6 %).
planner: {model: default, measurement_noise: {model: edge, floor_px: 0.1}, objective: min_probability, seed: 0}
