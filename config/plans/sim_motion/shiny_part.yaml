recipe_digest: 4df8977f08f15d0e1ec0b66e9ae8226ee8669cc9b5ca13c73ad2cfbc00273bf1
entities:
  platform_front: {nominal_mm: 100.0, tolerance_mm: 0.3, threshold: 0.95}
  left_bottom: {nominal_mm: 80.0, tolerance_mm: 0.3, threshold: 0.95}
  front_height: {nominal_mm: 20.0, tolerance_mm: 0.1, threshold: 0.95}
settings:
- index: 0
  base_T_tcp:
  - [0.40669736473183005, -0.6247073838020558, 0.6665867821547138, -377.28824464139007]
  - [-0.32536842906357083, -0.7808589402851139, -0.5332866965765349, -362.1617017316632]
  - [0.8536583853561619, -9.477511945867455e-17, -0.5208333333333333, 232.28427500000004]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 562
  aperture_step: 62
  entities:
    platform_front: {mean_mm: 1.5945136849172639e-06, sd_mm: 0.02160269810995617, p_planned: 0.9994829966031276}
    left_bottom: {mean_mm: 1.3212780020745164e-06, sd_mm: 0.017155283150990828, p_planned: 0.9999898126699632}
    front_height: {mean_mm: 3.2313561286614925e-07, sd_mm: 0.011380958581845752, p_planned: 0.9719546564205656}
model:
  error_model: default
  objective: min_probability
  optimizer: default
  seed: 0
  groups: auto
  parameters:
    basis: tolerance
    capability: 0.25
    accuracy: 0.98
    probability_threshold: 0.95
    min_feature_mm: 1.0
    translation_var_mm2: [0.0025, 0.0025, 0.0025]
    rotation_var_rad2: [1.0e-08, 1.0e-08, 1.0e-08]
    measurement_noise: {model: edge, sigma_px: 0.0800641985042064, dn_per_radiance_f8: 166.0, e_per_dn: 47.06, read_noise_e: 8.0,
      contrast: 0.3, floor_px: 0.08}
    camera:
      pixel_pitch_mm: [0.00345, 0.00345]
      width_px: 2448
      height_px: 2048
      focal_length_mm: 16.0
      f_number: 8.0
  capability:
    basis: tolerance
    k: 0.25
    threshold: 0.95
    certified: false
    max_remeasure: 2
    entities:
      platform_front:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000286
        probability: 0.9994829966031276
        u95_mm: 0.043497202121763744
        tur: 6.896995332255992
        predicted_cg: 0.9016546592335174
        mean_mm: 1.5945136849172639e-06
        sd_mm: 0.02218144141461176
        budget: {robot_repeatability: 0.003509210315100421, robot_systematic: 0.01717677322922957, localisation: 0.012622221257124254,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.005033863144948379}
        shared_sd_mm: 0.017899198773421318
        independent_sd_mm: 0.013100955175078135
        process_sd_mm: 0.1
        false_reject_rate: 0.00449946018703613
        false_accept_rate: 7.586758436031621e-05
        p_conforming: 0.9972824410883627
        p_accept: 0.992871076033816
      left_bottom:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9999898126699632
        u95_mm: 0.03499894365818258
        tur: 8.571687275191845
        predicted_cg: 1.1200422809595107
        mean_mm: 1.3212780020745164e-06
        sd_mm: 0.017856468760149416
        budget: {robot_repeatability: 0.0028960431710922736, robot_systematic: 0.013995040762039203, localisation: 0.009489758035058497,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.004954769120581265}
        shared_sd_mm: 0.014846242048727499
        independent_sd_mm: 0.009921823099248822
        process_sd_mm: 0.08
        false_reject_rate: 0.00046564596967425413
        false_accept_rate: 5.4299553555003945e-06
        p_conforming: 0.999823167192569
        p_accept: 0.9993630335197343
      front_height:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.1
        k: 0.25
        requirement_mm: 0.02499999999999947
        probability: 0.9719546564205656
        u95_mm: 0.026413107721410072
        tur: 3.7859990219530846
        predicted_cg: 0.49482840813680373
        mean_mm: 3.2313561286614925e-07
        sd_mm: 0.013472683776925667
        budget: {robot_repeatability: 0.0006492297023952509, robot_systematic: 0.0031548263888323907, localisation: 0.010915667156280754,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.007210200408877983}
        shared_sd_mm: 0.007870191832468726
        independent_sd_mm: 0.010934957186618455
        process_sd_mm: 0.02
        false_reject_rate: 0.00014089232564548981
        false_accept_rate: 4.62083880789948e-08
        p_conforming: 0.9999994259448393
        p_accept: 0.9998585799084618
        part_form_uncorrected_mm: 0.03241739702048262
        corner_correction:
          neighbours: [platform_front, left_bottom]
          residual_mm: 0.007210200408877983
    false_reject_rate: 0.005103204076691958
    false_accept_rate: 8.1244454168794e-05
    p_conforming: 0.9971055164406074
  candidates: 3787
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        front_height:
          neighbours:
          - {g: -0.24415594408022645, cad_mm: 100.0, setting: 0, entity: platform_front}
          - {g: -0.2665656518824587, cad_mm: 80.0, setting: 0, entity: left_bottom}
          part_form_mm: 0.03241739702048262
          residual_mm: 0.007210200408877983
  format: viper-plan/1
  recipe_name: shiny_part
  complete: true
  worst_probability: 0.9719546564205656
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [0.40669736473183005, -0.32536842906357083, 0.8536583853561619, -20.33486823659153]
    - [-0.6247073838020558, -0.7808589402851139, -9.477511945867455e-17, 31.235369190102777]
    - [0.6665867821547138, -0.5332866965765349, -0.5208333333333333, 352.6564688922644]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.35930993099597136, -1.2758108024416788, 1.8742375969186154, -1.4716904672723066, -0.7471602012224267, -3.9933547697665635]
    focus_distance_mm: 363.14117113027686
    image_distance_mm: 16.737452141347784
    f_number: 29.13856458940595
    source: sphere
    entities:
      platform_front: {image_mean_mm: 4.96400874386003e-08, image_sd_mm: 0.0006725309624066051, object_per_image: 32.121492269519344,
        mse_mm2: 4.522978978596928e-07, dL_mm: 0.0023348852964459464, image_length_px: 902.3711290612011, binding: focus,
        margin: -0.00925063581530651, sigma_px: 0.0805389535929697}
      left_bottom: {image_mean_mm: 5.460099896470687e-08, image_sd_mm: 0.0007089315012403243, object_per_image: 24.198788064822175,
        mse_mm2: 5.02583876432129e-07, dL_mm: 0.00309932876799853, image_length_px: 958.2465756130358, binding: focus, margin: -0.0038484555825027654,
        sigma_px: 0.08037619266314937}
      front_height: {image_mean_mm: 1.174683692009108e-08, image_sd_mm: 0.00041372804213514816, object_per_image: 27.50830841223969,
        mse_mm2: 1.7117089298697112e-07, dL_mm: 0.0009088163337908426, image_length_px: 210.7400194297651, binding: focus,
        margin: -0.07749761814547469, sigma_px: 0.08133028736987097}
  base_T_part:
  - [1.0, 0.0, 0.0, -130.0]
  - [0.0, 1.0, 0.0, -600.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  home_base_T_tcp:
  - [-0.9999999999964793, 0.0, 2.65358979335273e-06, -130.0]
  - [0.0, 1.0, 0.0, -600.0]
  - [-2.65358979335273e-06, 0.0, -0.9999999999964793, 480.0]
  - [0.0, 0.0, 0.0, 1.0]
  tour_cost: 5.444143061971121
  motion:
    model_digest: sha256:945f1edd5f342a8bc752ea5df310f6ca
    robot_model: ur5e
    clearance_mm: 5.0
    home_joints_rad: [1.138555333226094, -1.315271998843631, 1.3002294200771, -1.5557526364217154, -1.5707939172577108, -0.43224099357014145]
    moves:
    - to: 0
      from: [home]
      strategy: direct
      via: []
      min_clearance_mm: 100.78006424496482
      nearest: [upper_arm, table]
      samples: 57
    settings:
    - index: 0
      branches: 8
      free_branches: 3
      clearance_mm: 101.31815760982857
      nearest: [upper_arm, table]
      limit_margin_rad: 4.697172968694607
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:11fb8a858baaf4899ee08242ce2deae1ddc09cb7aa2bf6ff2bbf09099ffcb3b5
