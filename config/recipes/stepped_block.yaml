# Stepped block (like seed 001 Fig. 8): an L profile 300 mm long (x) and 150 mm high, with a
# 150 mm long, 75 mm high step, extruded 200 mm in y. Entities e1..e7 are the step's edges;
# e3 (the inner corner at the foot of the riser) is concave: it needs the camera in front of
# both the riser and the lower top face.
# Camera and robot error as in pocket_block.yaml (5 MP, 3.45 um, 16 mm lens; UR5e-class errors).
name: stepped_block
description: stepped block, the seven step edges
part: {mesh: ../parts/stepped_block.stl}
entities:
  - {name: e1, endpoints: [[0, 0, 150], [150, 0, 150]], nominal_mm: 150.0, tolerance_mm: 0.4}
  - {name: e2, endpoints: [[150, 0, 150], [150, 200, 150]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: e3, endpoints: [[150, 0, 75], [150, 200, 75]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: e4, endpoints: [[150, 0, 75], [300, 0, 75]], nominal_mm: 150.0, tolerance_mm: 0.4}
  - {name: e5, endpoints: [[300, 0, 75], [300, 200, 75]], nominal_mm: 200.0, tolerance_mm: 0.5}
  - {name: e6, endpoints: [[150, 0, 75], [150, 0, 150]], nominal_mm: 75.0, tolerance_mm: 0.3}
  - {name: e7, endpoints: [[300, 0, 0], [300, 0, 75]], nominal_mm: 75.0, tolerance_mm: 0.3}
requirements: {probability_threshold: 0.95, capability: 0.25, process_relative_sd: 0.001, min_feature_mm: 1.0}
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
# This recipe keeps 0.2 px (3.3 x the largest; its localisation term is 2-4x what the part shows):
# at 0.08 the default cover, blind to part_form, takes 2 settings instead of 3 (predicted false
# rejects 5.8 % against 4.9 %), and none of its 2-setting covers has a collision-free tour on
# config/cells/sim_motion.yaml, so that cell would get no plan (docs/planning.md, "The localisation floor").
planner: {model: default, measurement_noise: {model: edge, floor_px: 0.2}, objective: min_probability, seed: 0}
