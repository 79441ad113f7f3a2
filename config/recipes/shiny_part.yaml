# Example recipe: a plate with a polished crowned ridge, inspected with a
# laser-line sensor (one laser, two cameras 180 deg apart, seed 003 Fig. 2).
# `viper setup config/recipes/shiny_part.yaml --sensor structured-light`
# The standard sections (entities .. planner) keep this a full recipe for the camera
# planner; `viper setup --sensor structured-light` reads part.mesh and structured_light.
name: shiny_part
description: plate with a polished crowned ridge and a chamfered end (structured-light example)
part:
  mesh: ../parts/shiny_ridge.stl      # relative to this file; mm
  # regenerate with: python -m planner.structured_light.example_part config/parts/shiny_ridge.stl
entities:                             # straight edges of the block
  - {name: platform_front, endpoints: [[0, 0, 0], [100, 0, 0]], nominal_mm: 100.0, tolerance_mm: 0.3}
  - {name: left_bottom, endpoints: [[0, 0, -20], [0, 80, -20]], nominal_mm: 80.0, tolerance_mm: 0.3}
  - {name: front_height, endpoints: [[0, 0, -20], [0, 0, 0]], nominal_mm: 20.0, tolerance_mm: 0.1}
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
# This recipe uses it.
planner: {model: default, measurement_noise: {model: edge, floor_px: 0.08}, objective: min_probability, seed: 0}

structured_light:
  surfaces:                           # faces to inspect
    select: normal_cone               # all | normal_cone | faces
    axis: [0, 0, 1]
    half_angle_deg: 80                # the top: platform and ridge, not the walls
  diffuse:
    default: 1.0                      # k_d = 1: fully diffuse (machined)
    regions:
      - name: polished_crest
        kd: 0.05                      # shiny spot (seed 003 sec. 3)
        box_mm: {min: [30, 40, 0], max: [90, 60, 40]}
  sensor:
    standoff_mm: 600                  # laser to part reference point
    k_c: 4.0e+5                       # aperture length factor of eq. (1), mm^2
    cameras:
      - {name: right, baseline_mm: 220, twist_offset_deg: 0}
      - {name: left,  baseline_mm: 220, twist_offset_deg: 180}
    depth_of_field_mm: 81
    max_magnification_error_pct: 14
    min_triangulation_deg: 20         # resolution needs a large enough laser-camera angle
    min_sensitivity: 0.0
  existing:                           # the setup in use before optimisation
    elevation_deg: 70
    azimuth_deg: -90
    twist_deg: 0
  refine: {perturbations: 8, perturbation_deg: 10, seed: 0}
  grid:
    half_width_deg: 6
    step_deg: 2
    standoffs_mm: [520, 600, 680]
    baseline_scales: [1.0, 1.1]
