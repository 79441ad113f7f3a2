recipe_digest: 4df8977f08f15d0e1ec0b66e9ae8226ee8669cc9b5ca13c73ad2cfbc00273bf1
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
    front_height: {mean_mm: 3.243151502019747e-07, sd_mm: 0.00849019517686838, p_planned: 0.9967659941633776}
- index: 1
  base_T_tcp:
  - [0.8407338959674469, 0.44247098154632536, 0.31206721497271955, -275.49514507094773]
  - [0.41481654519968003, -0.8967828223652766, 0.1539733851650032, -671.7870347694341]
  - [0.3479852726768764, -3.8634126195633156e-17, -0.9375, 427.09076749999997]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 707
  aperture_step: 32
  entities:
    platform_front: {mean_mm: 1.6290017903718764e-06, sd_mm: 0.016714326091275118, p_planned: 0.9999949224108502}
    left_bottom: {mean_mm: 1.2857350425225218e-06, sd_mm: 0.01425734839440054, p_planned: 0.9999998562929582}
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
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9999949224108502
        u95_mm: 0.03328220931416488
        tur: 9.013824688384501
        predicted_cg: 1.177903212224299
        mean_mm: 1.6290017903718764e-06
        sd_mm: 0.016979323761442938
        budget: {robot_repeatability: 0.0025818911145019086, robot_systematic: 0.01229775059878671, localisation: 0.01102124604909384,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.00298809963089107}
        shared_sd_mm: 0.012655568307827597
        independent_sd_mm: 0.011319630126546118
        process_sd_mm: 0.1
        false_reject_rate: 0.002715904550024872
        false_accept_rate: 6.568973363284375e-05
        p_conforming: 0.9972824410883627
        p_accept: 0.9946396069025838
        part_form_uncorrected_mm: 0.00332391755983187
        corner_correction:
          neighbours: [front_height]
          residual_mm: 0.00298809963089107
      left_bottom:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9999998562929582
        u95_mm: 0.028061033401835113
        tur: 10.690981893075286
        predicted_cg: 1.396974831531732
        mean_mm: 1.2857350425225218e-06
        sd_mm: 0.014316650199109692
        budget: {robot_repeatability: 0.0019485840318354077, robot_systematic: 0.009371031109141902, localisation: 0.010566871772691513,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0013017258104276975}
        shared_sd_mm: 0.009461010206845723
        independent_sd_mm: 0.010745034145577604
        process_sd_mm: 0.08
        false_reject_rate: 0.0002482283360601584
        false_accept_rate: 5.358951562648417e-06
        p_conforming: 0.999823167192569
        p_accept: 0.9995803417029852
        part_form_uncorrected_mm: 0.0014480204189432292
        corner_correction:
          neighbours: [front_height]
          residual_mm: 0.0013017258104276975
      front_height:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.1
        k: 0.25
        requirement_mm: 0.024999999999999467
        probability: 0.9967659941633776
        u95_mm: 0.017476633132911677
        tur: 5.721925913274556
        predicted_cg: 0.7477073420771242
        mean_mm: 3.243151502019747e-07
        sd_mm: 0.008916144447835337
        budget: {robot_repeatability: 0.0007303392071780606, robot_systematic: 0.0035671165924943756, localisation: 0.007669791260228209,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.002722906112447088}
        shared_sd_mm: 0.004487598297714536
        independent_sd_mm: 0.007704485273722995
        process_sd_mm: 0.02
        false_reject_rate: 1.4746694555175088e-05
        false_accept_rate: 3.8901148966832926e-08
        p_conforming: 0.9999994286962506
        p_accept: 0.9999847209112692
        part_form_uncorrected_mm: 0.015848497125561387
        corner_correction:
          neighbours: [platform_front, left_bottom]
          residual_mm: 0.002722906112447088
    false_reject_rate: 0.0029781617149522432
    false_accept_rate: 7.102962876937013e-05
    p_conforming: 0.9971055191840563
  candidates: 3787
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        front_height:
          neighbours:
          - {g: 0.14556863556780536, cad_mm: 100.0, setting: 1, entity: platform_front}
          - {g: 0.07833480281797872, cad_mm: 80.0, setting: 1, entity: left_bottom}
          part_form_mm: 0.015848497125561387
          residual_mm: 0.002722906112447088
      '1':
        platform_front:
          neighbours:
          - {g: -0.1661958779915935, cad_mm: 20.0, setting: 0, entity: front_height}
          part_form_mm: 0.00332391755983187
          residual_mm: 0.00298809963089107
        left_bottom:
          neighbours:
          - {g: 0.07240102094716146, cad_mm: 20.0, setting: 0, entity: front_height}
          part_form_mm: 0.0014480204189432292
          residual_mm: 0.0013017258104276975
  format: viper-plan/1
  recipe_name: shiny_part
  complete: true
  worst_probability: 0.9967659941633776
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.3108645072006813, 0.16969763092234183, 0.9351823203109767, 15.543225360034063]
    - [0.47914625201602373, 0.877735079154865, -1.0382609442316245e-16, -23.95731260080119]
    - [-0.8208423279423854, 0.44808910372865296, -0.3541666666666667, 292.6524223971192]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.7258913012622992, -0.43335472902094585, 0.7194022304342057, -0.8424002994035598, -2.4065043855903787, 1.1385908202704778]
    focus_distance_mm: 296.1004626569729
    image_distance_mm: 16.913957790614262
    f_number: 8.0
    source: sphere
    entities:
      front_height: {image_mean_mm: 1.652320045315584e-08, image_sd_mm: 0.00043255825916996884, object_per_image: 19.627865141588373,
        mse_mm2: 1.8710664784917012e-07, dL_mm: 0.0012736993972425651, image_length_px: 295.3505848678475, binding: focus,
        margin: -0.05276818345674769, sigma_px: 0.08008964822545965}
  - index: 1
    cam_T_part:
    - [0.8407338959674469, 0.41481654519968003, 0.3479852726768764, 3.4798527267687547]
    - [0.44247098154632536, -0.8967828223652766, -3.8634126195633156e-17, 6.719086095644671e-15]
    - [0.31206721497271955, 0.1539733851650032, -0.9375, 396.855152]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.9730246371445885, -0.9225192260198711, 0.7950960985423637, -1.1308617820789355, -1.398651704769116, 2.058283620294327]
    focus_distance_mm: 411.71088746569075
    image_distance_mm: 16.646936963598698
    f_number: 8.0
    source: sphere
    entities:
      platform_front: {image_mean_mm: 5.770030351467399e-08, image_sd_mm: 0.0005920323072755162, object_per_image: 28.23211822373861,
        mse_mm2: 3.505022561872962e-07, dL_mm: 0.0026565488074833886, image_length_px: 1026.6855294621403, binding: focus,
        margin: -0.01854362667105647, sigma_px: 0.08001163428427958}
      left_bottom: {image_mean_mm: 4.752628348894269e-08, image_sd_mm: 0.0005270127663810894, object_per_image: 27.05313666745385,
        mse_mm2: 2.7774245818739637e-07, dL_mm: 0.0027723217799816625, image_length_px: 857.1429657913995, binding: focus,
        margin: -0.11933949483438255, sigma_px: 0.08005615321620659}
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
  tour_cost: 5.575854756669313
  motion:
    model_digest: sha256:945f1edd5f342a8bc752ea5df310f6ca
    robot_model: ur5e
    clearance_mm: 5.0
    home_joints_rad: [1.138555333226094, -1.315271998843631, 1.3002294200771, -1.5557526364217154, -1.5707939172577108, -0.43224099357014145]
    moves:
    - to: 0
      from: [home, 1]
      strategy: direct
      via: []
      min_clearance_mm: 61.05651376566674
      nearest: [camera, table]
      samples: 92
    - to: 1
      from: [0]
      strategy: direct
      via: []
      min_clearance_mm: 61.05651376566674
      nearest: [camera, table]
      samples: 42
    settings:
    - index: 0
      branches: 4
      free_branches: 3
      clearance_mm: 61.05651376567122
      nearest: [camera, table]
      limit_margin_rad: 3.876680921589208
    - index: 1
      branches: 4
      free_branches: 4
      clearance_mm: 100.77781915816655
      nearest: [upper_arm, table]
      limit_margin_rad: 4.224901686884173
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:e9953ce30341c2ed22ec37cc3cc59efa5630744b06bfd5351e1a205881a95ddd
