recipe_digest: a41e98df8e2db05bf1a4f8dbea7dd50c06a7a117af953373efc2c12eafd20238
entities:
  platform_front: {nominal_mm: 100.0, tolerance_mm: 0.3, threshold: 0.95}
  left_bottom: {nominal_mm: 80.0, tolerance_mm: 0.3, threshold: 0.95}
  front_height: {nominal_mm: 20.0, tolerance_mm: 0.1, threshold: 0.95}
settings:
- index: 0
  base_T_tcp:
  - [-0.3108645072006813, 0.47914625201602373, -0.8208423279423854, 175.782928987879]
  - [0.16969763092234183, 0.877735079154865, 0.44808910372865296, -739.6291827281511]
  - [0.9351823203109767, -1.0382609442316245e-16, -0.3541666666666667, 110.361983375]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 287
  aperture_step: 32
  entities:
    front_height: {mean_mm: 3.243151502019747e-07, sd_mm: 0.010251772210186047, p_planned: 0.9852558339025135}
- index: 1
  base_T_tcp:
  - [0.44346511088204404, -0.854665731357403, 0.2699725598532036, -341.4301515578801]
  - [-0.7300269788677818, -0.5191786663984906, -0.4444256096152245, -169.63680108420223]
  - [0.5199993322645284, -5.773152314697865e-17, -0.8541666666666666, 827.1393257291666]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1251
  aperture_step: 32
  entities:
    platform_front: {mean_mm: 1.5380683330166984e-06, sd_mm: 0.02932721071158572, p_planned: 0.9894527559921384}
    left_bottom: {mean_mm: 1.2395593013833729e-06, sd_mm: 0.030272232208213297, p_planned: 0.9867700261496861}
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
    measurement_noise: {model: edge, sigma_px: 0.10005136621816299, dn_per_radiance_f8: 166.0, e_per_dn: 47.06, read_noise_e: 8.0,
      contrast: 0.3, floor_px: 0.1}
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
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9894527559921384
        u95_mm: 0.057623298944755395
        tur: 5.206227437405414
        predicted_cg: 0.6804113127041559
        mean_mm: 1.5380683330166984e-06
        sd_mm: 0.02939398511837506
        budget: {robot_repeatability: 0.0011440141314160838, robot_systematic: 0.005603839307193927, localisation: 0.02876410096442658,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.001980170076987556}
        shared_sd_mm: 0.00594340714696954
        independent_sd_mm: 0.02878684200506554
        process_sd_mm: 0.1
        false_reject_rate: 0.0044623843931606705
        false_accept_rate: 0.0001101106135102574
        p_conforming: 0.9972824410883627
        p_accept: 0.9929422941011872
      left_bottom:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9867700261496861
        u95_mm: 0.06007843618408913
        tur: 4.993472184940966
        predicted_cg: 0.6525716210952692
        mean_mm: 1.2395593013833729e-06
        sd_mm: 0.0306479769476218
        budget: {robot_repeatability: 0.001056838224588629, robot_systematic: 0.005034350776026579, localisation: 0.02983197022905108,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.00478439635334868}
        shared_sd_mm: 0.006945151992722374
        independent_sd_mm: 0.029850684326828116
        process_sd_mm: 0.08
        false_reject_rate: 0.0007912321743833587
        false_accept_rate: 9.638274097314188e-06
        p_conforming: 0.999823167192569
        p_accept: 0.9990417132080898
      front_height:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.1
        k: 0.25
        requirement_mm: 0.024999999999999467
        probability: 0.9852558339025135
        u95_mm: 0.03699651903950219
        tur: 2.7029569969333407
        predicted_cg: 0.35319688299669216
        mean_mm: 3.243151502019747e-07
        sd_mm: 0.0188752137620906
        budget: {robot_repeatability: 0.0007303392071780606, robot_systematic: 0.0035671165924943756, localisation: 0.009583377133542055,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.015848497125561387}
        shared_sd_mm: 0.016244974051175833
        independent_sd_mm: 0.00961116603962486
        process_sd_mm: 0.02
        false_reject_rate: 0.003896209049937786
        false_accept_rate: 4.112622460306235e-08
        p_conforming: 0.9999994209596227
        p_accept: 0.9961032552919719
    false_reject_rate: 0.009125839403625324
    false_accept_rate: 0.00011914912613752993
    p_conforming: 0.9971055114698175
  candidates: 3787
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  format: viper-plan/1
  recipe_name: shiny_part
  complete: true
  worst_probability: 0.9852558339025135
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.3108645072006813, 0.16969763092234183, 0.9351823203109767, 15.543225360034063]
    - [0.47914625201602373, 0.877735079154865, -1.0382609442316245e-16, -23.95731260080119]
    - [-0.8208423279423854, 0.44808910372865296, -0.3541666666666667, 292.6524223971192]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-1.0913104215875173, -2.743344548283534, -0.6323411202340595, -2.4794491508924943, 1.0221134612388887, 1.3371711005559253]
    focus_distance_mm: 296.1004626569729
    image_distance_mm: 16.913957790614262
    f_number: 8.0
    source: sphere
    entities:
      front_height: {image_mean_mm: 1.652320045315584e-08, image_sd_mm: 0.000522307043391293, object_per_image: 19.627865141588373,
        mse_mm2: 2.7280464784917015e-07, dL_mm: 0.0012736993972425651, image_length_px: 295.3505848678475, binding: focus,
        margin: -0.05276818345674769, sigma_px: 0.10007173303624692}
  - index: 1
    cam_T_part:
    - [0.44346511088204404, -0.7300269788677818, 0.5199993322645284, -22.173255544102172]
    - [-0.854665731357403, -0.5191786663984906, -5.773152314697865e-17, 42.73328656787015]
    - [0.2699725598532036, -0.4444256096152245, -0.8541666666666666, 894.8596070073397]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-2.463811804556238, -1.6582354579177012, -0.5361575527417353, -2.4381062765146555, 2.1123676768029234, -2.987512869694194]
    focus_distance_mm: 898.1555733761027
    image_distance_mm: 16.290198245894725
    f_number: 8.0
    source: sphere
    entities:
      platform_front: {image_mean_mm: 2.6091625349789587e-08, image_sd_mm: 0.0004975036401277519, object_per_image: 58.948735941017254,
        mse_mm2: 2.475098726211366e-07, dL_mm: 0.0012722919126721584, image_length_px: 491.70701939018744, binding: focus,
        margin: -0.7170907592485491, sigma_px: 0.10000972078731414}
      left_bottom: {image_mean_mm: 2.0300839773424787e-08, image_sd_mm: 0.0004957824405472134, object_per_image: 61.05950863205385,
        mse_mm2: 2.458002287670753e-07, dL_mm: 0.0012283099173292524, image_length_px: 379.7673174351168, binding: focus,
        margin: -0.6423994802264167, sigma_px: 0.10013699140920615}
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
  tour_cost: 9.772865470294066
  motion:
    model_digest: sha256:945f1edd5f342a8bc752ea5df310f6ca
    robot_model: ur5e
    clearance_mm: 5.0
    home_joints_rad: [-1.5652934590182306, -1.8263206506219856, -1.3002297116536055, -1.5858386035068186, 1.570798980344513,
      0.005502867776685516]
    moves:
    - to: 0
      from: [home, 1]
      strategy: direct
      via: []
      min_clearance_mm: 61.0565135152411
      nearest: [camera, table]
      samples: 137
    - to: 1
      from: [0]
      strategy: direct
      via: []
      min_clearance_mm: 61.05651376562613
      nearest: [camera, table]
      samples: 96
    settings:
    - index: 0
      branches: 4
      free_branches: 3
      clearance_mm: 61.05651376567122
      nearest: [camera, table]
      limit_margin_rad: 3.876680921589208
    - index: 1
      branches: 2
      free_branches: 2
      clearance_mm: 100.73686268818875
      nearest: [upper_arm, table]
      limit_margin_rad: 3.295672437487347
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:9d844677cb4b599901fe1611e931ab82703410a6e5e3cad0ee4619745c76a09c
