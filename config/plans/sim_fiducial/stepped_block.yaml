recipe_digest: 3605406b4e2add7a56e3fe1a939f17a53670496de2282f74957871907787b983
entities:
  e1: {nominal_mm: 150.0, tolerance_mm: 0.4, threshold: 0.95}
  e2: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  e3: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  e4: {nominal_mm: 150.0, tolerance_mm: 0.4, threshold: 0.95}
  e5: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  e6: {nominal_mm: 75.0, tolerance_mm: 0.3, threshold: 0.95}
  e7: {nominal_mm: 75.0, tolerance_mm: 0.3, threshold: 0.95}
settings:
- index: 0
  base_T_tcp:
  - [-0.9320324238132276, 0.3548254132038037, -0.07358319852785829, -10.765791255788155]
  - [0.3623748900804803, 0.9126150816504521, -0.18925684078336177, -376.2291016296087]
  - [0.0, -0.20305821551685357, -0.9791666666666667, 738.6216363958334]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 959
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.367394509506096e-06, sd_mm: 0.035890890395581326, p_planned: 0.9946673715123718}
- index: 1
  base_T_tcp:
  - [-0.5612427310765823, -0.06682285262856677, -0.8249492730951886, 634.6284344616273]
  - [-0.03758785460356872, 0.9977648552472577, -0.05524895310972082, -358.8826508171838]
  - [0.8267972847076848, -9.179293821800325e-17, -0.5624999999999999, 391.81159425]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1039
  aperture_step: 32
  entities:
    e2: {mean_mm: 3.3569072307342354e-06, sd_mm: 0.039918398277635436, p_planned: 0.9982706938416698}
    e3: {mean_mm: 3.208458003351888e-06, sd_mm: 0.04156630927419632, p_planned: 0.9973637121331784}
- index: 2
  base_T_tcp:
  - [-0.24239610762582675, -0.8324845590773601, -0.49821038317724964, 416.4981272166282]
  - [-0.3642119945963433, 0.5540482460018922, -0.7485854420801809, -48.42337343413576]
  - [0.8992184106211358, -5.506124741507722e-17, -0.43749999999999795, 244.3034970142799]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 865
  aperture_step: 32
  entities:
    e7: {mean_mm: 1.2007985896831794e-06, sd_mm: 0.032891747896605504, p_planned: 0.9774045967155877}
- index: 3
  base_T_tcp:
  - [-0.3548254132038038, -0.9320324238132275, -0.07358319852785832, 225.02172801682184]
  - [-0.9126150816504519, 0.36237489008048046, -0.18925684078336177, -248.483476836595]
  - [0.20305821551685357, -2.2543990620610807e-17, -0.9791666666666666, 807.1704287708334]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1122
  aperture_step: 32
  entities:
    e4: {mean_mm: 2.422367264677611e-06, sd_mm: 0.0452646444161125, p_planned: 0.9728413366043395}
    e5: {mean_mm: 3.1341420379483886e-06, sd_mm: 0.04518778252115621, p_planned: 0.9943292247026463}
- index: 4
  base_T_tcp:
  - [-0.6941025777275481, -0.07498709463562599, -0.7159598782264832, 428.1184296745677]
  - [0.7198761085019929, -0.07230235184662126, -0.6903265591917164, -31.043727097737317]
  - [0.0, -0.9945598551900007, 0.10416666666666907, 75.80812521581066]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 976
  aperture_step: 32
  entities:
    e6: {mean_mm: 1.1859438416974555e-06, sd_mm: 0.03442961113843338, p_planned: 0.9706205649557855}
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
    measurement_noise: {model: edge, sigma_px: 0.2000256880556119, dn_per_radiance_f8: 166.0, e_per_dn: 47.06, read_noise_e: 8.0,
      contrast: 0.3, floor_px: 0.2}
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
      e1:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9946673715123718
        u95_mm: 0.06510538381502949
        tur: 6.143885137616846
        predicted_cg: 0.802881126021981
        mean_mm: 2.367394509506096e-06
        sd_mm: 0.03321371720218592
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03308986728499923, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0011621330120557309, fiducial_pose: 0.0026193778479266213}
        shared_sd_mm: 0.0011621330120557309
        independent_sd_mm: 0.033193379720195273
        process_sd_mm: 0.15
        false_reject_rate: 0.006682980503668992
        false_accept_rate: 0.00022757607026131738
        p_conforming: 0.9923240712844806
        p_accept: 0.9859199649330264
        part_form_uncorrected_mm: 0.002700199587828365
        corner_correction:
          neighbours: [e2, e6]
          residual_mm: 0.0011621330120557309
      e2:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9982706938416698
        u95_mm: 0.07121870144274023
        tur: 7.020627866993609
        predicted_cg: 0.9174401076963038
        mean_mm: 3.3569072307342354e-06
        sd_mm: 0.03633298027163156
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.035697696337276826, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0035626155192877342, fiducial_pose: 0.005750452355430042}
        shared_sd_mm: 0.0035626155192877342
        independent_sd_mm: 0.03615789299835512
        process_sd_mm: 0.2
        false_reject_rate: 0.0077675698124970586
        false_accept_rate: 0.0002883087546117492
        p_conforming: 0.987650665695188
        p_accept: 0.9802673289536532
        part_form_uncorrected_mm: 0.01518737467409593
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.0035626155192877342
      e3:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9973637121331784
        u95_mm: 0.07641181547082482
        tur: 6.5434906489155145
        predicted_cg: 0.8553800939499225
        mean_mm: 3.208458003351888e-06
        sd_mm: 0.0389690309244966
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03827000566313821, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.004472565977467654, fiducial_pose: 0.005829939220518532}
        shared_sd_mm: 0.004472565977467654
        independent_sd_mm: 0.03871151669428067
        process_sd_mm: 0.2
        false_reject_rate: 0.008545147868687793
        false_accept_rate: 0.000306826407120824
        p_conforming: 0.987650665695188
        p_accept: 0.9795178711213355
        part_form_uncorrected_mm: 0.013978003045637896
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.004472565977467654
      e4:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000565
        probability: 0.9728413366043395
        u95_mm: 0.08689438857097188
        tur: 4.603289194828685
        predicted_cg: 0.6015402246201694
        mean_mm: 2.422367264677611e-06
        sd_mm: 0.044330645857481615
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.04388254471498796, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.005327008578960143, fiducial_pose: 0.003339372857022558}
        shared_sd_mm: 0.005327008578960143
        independent_sd_mm: 0.04400942105664578
        process_sd_mm: 0.15
        false_reject_rate: 0.010450798978112769
        false_accept_rate: 0.00028633508294830537
        p_conforming: 0.9923240712844806
        p_accept: 0.9822398269772924
        part_form_uncorrected_mm: 0.013957649987674039
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.005327008578960143
      e5:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9943292247026463
        u95_mm: 0.08569413400423274
        tur: 5.83470509166127
        predicted_cg: 0.7625801214429702
        mean_mm: 3.1341420379483886e-06
        sd_mm: 0.04371125393389392
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.042684447620321114, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.007439572442806053, fiducial_pose: 0.005776193702574446}
        shared_sd_mm: 0.007439572442806053
        independent_sd_mm: 0.043073500929708484
        process_sd_mm: 0.2
        false_reject_rate: 0.010100192116731766
        false_accept_rate: 0.0003399728309208861
        p_conforming: 0.987650665695188
        p_accept: 0.9780151770583694
        part_form_uncorrected_mm: 0.012887891039057884
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.007439572442806053
      e6:
        setting: 4
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000005
        probability: 0.9706205649557855
        u95_mm: 0.06628146039816783
        tur: 4.526152534929551
        predicted_cg: 0.5914326296294175
        mean_mm: 1.1859438416974555e-06
        sd_mm: 0.033816193084462876
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03372509915559169, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.002268875685242812, fiducial_pose: 0.0010023995192025477}
        shared_sd_mm: 0.002268875685242812
        independent_sd_mm: 0.033739992854927944
        process_sd_mm: 0.075
        false_reject_rate: 0.00048663979380339745
        false_accept_rate: 3.838100756467248e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9994544202818331
        part_form_uncorrected_mm: 0.011085820745946332
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.002268875685242812
      e7:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000005
        probability: 0.9774045967155877
        u95_mm: 0.06367633655617679
        tur: 4.711326314059114
        predicted_cg: 0.6158266446940205
        mean_mm: 1.2007985896831794e-06
        sd_mm: 0.03247667208348414
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03165435457830347, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.007159953031469128, fiducial_pose: 0.00121290495767467}
        shared_sd_mm: 0.007159953031469128
        independent_sd_mm: 0.031677583591639594
        process_sd_mm: 0.075
        false_reject_rate: 0.00046192338316873425
        false_accept_rate: 3.773900679503539e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9994790709399879
        part_form_uncorrected_mm: 0.03002000920124942
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.007159953031469128
    false_reject_rate: 0.04370735488990585
    false_accept_rate: 0.0013481715110625903
    p_conforming: 0.9485551331128859
  candidates: 10262
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  fiducial_cover:
    cost: sum of (fiducial_pose / tolerance)^2, each entity at its cheapest chosen setting
    among: the covers of the fewest settings whose every entity is at P >= floor
    floor: 0.964375227641688
    floor_rule: threshold + 0.5 x (best worst P - threshold)
    why: the PnP term is independent per setting (the shared-corner correction leaves it whole), the markers a setting frames
      decide it, and P hardly tells it apart above the threshold
    chosen:
      worst_probability_assessed: 0.9737574010927654
      fiducial_pose_mm: {e1: 0.0026992892856785573, e2: 0.005906966122674884, e3: 0.00598861642229236, e4: 0.003418502243142233,
        e5: 0.005913064636061031, e6: 0.0010323037329192993, e7: 0.0012544560592366632}
      fiducial_pose_rms_mm: 0.004265002764254945
    recipe_objective:
      worst_probability_assessed: 0.9787504552833761
      fiducial_pose_mm: {e1: 0.007779289627885711, e2: 0.005906966122674884, e3: 0.00598861642229236, e4: 0.01972470013173832,
        e5: 0.011404855775033959, e6: 0.0037074387082270364, e7: 0.002354920665964637}
      fiducial_pose_rms_mm: 0.009781165619969251
  fiducials_digest: sha256:4a37a834204ddd0c22b0cfb878725016
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        e1:
          neighbours:
          - {g: -0.006185444476614064, cad_mm: 200.0, setting: 1, entity: e2}
          - {g: 0.03200191349606028, cad_mm: 75.0, setting: 4, entity: e6}
          part_form_mm: 0.002700199587828365
          residual_mm: 0.0011621330120557309
      '1':
        e2:
          neighbours:
          - {g: 0.09957608477898401, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: 0.036660422846233755, cad_mm: 75.0, setting: 4, entity: e6}
          part_form_mm: 0.01518737467409593
          residual_mm: 0.0035626155192877342
        e3:
          neighbours:
          - {g: -0.09039502671307277, cad_mm: 150.0, setting: 3, entity: e4}
          - {g: -0.0452768273693713, cad_mm: 75.0, setting: 4, entity: e6}
          part_form_mm: 0.013978003045637896
          residual_mm: 0.004472565977467654
      '2':
        e7:
          neighbours:
          - {g: -0.07585047059421866, cad_mm: 150.0, setting: 3, entity: e4}
          - {g: 0.1389021094091447, cad_mm: 200.0, setting: 3, entity: e5}
          part_form_mm: 0.03002000920124942
          residual_mm: 0.007159953031469128
      '3':
        e4:
          neighbours:
          - {g: -0.04558210895868151, cad_mm: 200.0, setting: 1, entity: e3}
          - {g: 0.011498924735064973, cad_mm: 200.0, setting: 3, entity: e5}
          - {g: -0.13336711406065763, cad_mm: 75.0, setting: 4, entity: e6}
          - {g: -0.03364430565966358, cad_mm: 75.0, setting: 2, entity: e7}
          part_form_mm: 0.013957649987674039
          residual_mm: 0.005327008578960143
        e5:
          neighbours:
          - {g: 0.012770032351554376, cad_mm: 150.0, setting: 3, entity: e4}
          - {g: 0.1699299602614281, cad_mm: 75.0, setting: 2, entity: e7}
          part_form_mm: 0.012887891039057884
          residual_mm: 0.007439572442806053
      '4':
        e6:
          neighbours:
          - {g: 0.04031748416721825, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: -0.046100311852370617, cad_mm: 200.0, setting: 1, entity: e2}
          - {g: -0.004789119737726761, cad_mm: 200.0, setting: 1, entity: e3}
          - {g: -0.004188372083212169, cad_mm: 150.0, setting: 3, entity: e4}
          part_form_mm: 0.011085820745946332
          residual_mm: 0.002268875685242812
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9706205649557855
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.9320324238132276, 0.3623748900804803, 0.0, 69.90243178599206]
    - [0.3548254132038037, 0.9126150816504521, -0.20305821551685357, 3.8468263372427316]
    - [-0.07358319852785829, -0.18925684078336177, -0.9791666666666667, 693.5392408895895]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.1789652404915794, -0.6952339600438413, -1.1133308284596208, 0.03333217145743772, -1.5665290805146261, -0.02057865815546256]
    focus_distance_mm: 540.4551201011378
    image_distance_mm: 16.48812565687343
    f_number: 8.0
    source: sphere
    entities:
      e1: {image_mean_mm: 6.981404505997252e-08, image_sd_mm: 0.0010584160051306385, object_per_image: 33.910003459510584,
        mse_mm2: 1.1202444447907003e-06, dL_mm: 0.0029489823001465692, image_length_px: 1282.1662174549576, binding: focus,
        margin: -0.24609036174443077, sigma_px: 0.20000142883512187}
  - index: 1
    cam_T_part:
    - [-0.5612427310765823, -0.03758785460356872, 0.8267972847076848, 110.12180843025517]
    - [-0.06682285262856677, 0.9977648552472577, -9.179293821800325e-17, -79.72962973615573]
    - [-0.8249492730951886, -0.05524895310972082, -0.5624999999999999, 798.4177892395287]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.5159782270579356, -0.3087899266751175, -0.32062276561032776, -0.09446001113036528, -2.126888854456775,
      1.1342170384137216]
    focus_distance_mm: 603.8535390319804
    image_distance_mm: 16.43548262109905
    f_number: 8.0
    source: sphere
    entities:
      e2: {image_mean_mm: 9.176396150906949e-08, image_sd_mm: 0.0010912039300685244, object_per_image: 36.58197810479722,
        mse_mm2: 1.190726025417618e-06, dL_mm: 0.0034169830740674273, image_length_px: 1584.687802466087, binding: sensor,
        margin: -0.174758673485494, sigma_px: 0.20000410640559532}
      e3: {image_mean_mm: 8.181232553416462e-08, image_sd_mm: 0.0010598974404656871, object_per_image: 39.21729375620846,
        mse_mm2: 1.1233825909989715e-06, dL_mm: 0.003187369347233672, image_length_px: 1478.2002769779663, binding: focus,
        margin: -0.351446147914794, sigma_px: 0.20000774450314196}
  - index: 2
    cam_T_part:
    - [-0.24239610762582675, -0.3642119945963433, 0.8992184106211358, 73.61432049642646]
    - [-0.8324845590773601, 0.5540482460018922, -5.506124741507722e-17, 210.2964970482881]
    - [-0.49821038317724964, -0.7485854420801809, -0.43749999999999795, 649.711655520075]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.9080460282494336, 0.5140701033428487, -2.094744525025723, 0.628521743740579, -2.574680245291062, 0.7009284724971367]
    focus_distance_mm: 483.0508474576271
    image_distance_mm: 16.54812019160981
    f_number: 8.0
    source: fiducial
    entities:
      e7: {image_mean_mm: 3.7019460706732325e-08, image_sd_mm: 0.0010140208185582527, object_per_image: 32.43695523270557,
        mse_mm2: 1.0282382218399892e-06, dL_mm: 0.0023121775598832707, image_length_px: 670.1963941690634, binding: focus,
        margin: -0.07446641263440369, sigma_px: 0.20001349030131998}
  - index: 3
    cam_T_part:
    - [-0.3548254132038038, -0.9126150816504519, 0.20305821551685357, 182.47976596242233]
    - [-0.9320324238132275, 0.36237489008048046, -2.2543990620610807e-17, 243.37223813592018]
    - [-0.07358319852785832, -0.18925684078336177, -0.9791666666666666, 802.1866666366938]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.941761570902666, -0.9235090307470335, -0.7920974112050647, -0.006908393741433372, -1.7084167140732784,
      -0.8394926667072768]
    focus_distance_mm: 691.2232833105958
    image_distance_mm: 16.37913384554046
    f_number: 8.0
    source: sphere
    entities:
      e4: {image_mean_mm: 5.3866299746129234e-08, image_sd_mm: 0.0010065521193148934, object_per_image: 44.96999563909491,
        mse_mm2: 1.0131471717988819e-06, dL_mm: 0.0022237049076578095, image_length_px: 966.8282207207322, binding: focus,
        margin: -0.4719680726931745, sigma_px: 0.20000224273669165}
      e5: {image_mean_mm: 7.165020940441041e-08, image_sd_mm: 0.0010330463779111966, object_per_image: 43.7422592899703, mse_mm2: 1.0671848240491954e-06,
        dL_mm: 0.002857648462356829, image_length_px: 1325.2862434118908, binding: focus, margin: -0.29192322796344455, sigma_px: 0.20000201081342422}
  - index: 4
    cam_T_part:
    - [-0.6941025777275481, 0.7198761085019929, 0.0, 56.99978500490918]
    - [-0.07498709463562599, -0.07230235184662126, -0.9945598551900007, 150.43101546634918]
    - [-0.7159598782264832, -0.6903265591917164, 0.10416666666666907, 648.5234279278525]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.9475673220755, 0.8584793367702055, -1.824640590927903, 1.1470941890773574, -2.5242467559295987, -2.993517247411781]
    focus_distance_mm: 552.3255813953488
    image_distance_mm: 16.47732200156101
    f_number: 8.0
    source: fiducial
    entities:
      e6: {image_mean_mm: 3.4315307134058967e-08, image_sd_mm: 0.0009962214391454807, object_per_image: 34.56019895332281,
        mse_mm2: 9.92457156990633e-07, dL_mm: 0.002170126396011072, image_length_px: 629.0221437713247, binding: focus, margin: -0.27696205599405516,
        sigma_px: 0.20000594661863558}
  base_T_part:
  - [1.0, 0.0, 0.0, -130.0]
  - [0.0, 1.0, 0.0, -490.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  home_base_T_tcp:
  - [-0.9999999999964793, 0.0, 2.65358979335273e-06, -130.0]
  - [0.0, 1.0, 0.0, -490.0]
  - [-2.65358979335273e-06, 0.0, -0.9999999999964793, 480.0]
  - [0.0, 0.0, 0.0, 1.0]
  tour_cost: 9.906665848288636
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:fca6e0605790645749b116c9542c50e785d053299dbb56d2653acbc9c1a3ebe8
