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
  - [-0.24239610762582842, -0.8324845590773594, -0.4982103831772501, 312.9249234360427]
  - [-0.36421199459634473, 0.5540482460018933, -0.7485854420801794, -272.5571552517804]
  - [0.899218410621135, -9.983329836384224e-17, -0.43750000000000006, 266.36926331250004]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 596
  aperture_step: 55
  entities:
    e4: {mean_mm: 2.426896955968229e-06, sd_mm: 0.03511874995911424, p_planned: 0.9955933379917441}
    e6: {mean_mm: 1.2671250166128017e-06, sd_mm: 0.02768641958795508, p_planned: 0.9932495212025505}
    e7: {mean_mm: 1.2689191330157818e-06, sd_mm: 0.028322683700895163, p_planned: 0.9919043441754225}
- index: 1
  base_T_tcp:
  - [0.0, -1.0, 0.0, -55.0]
  - [-1.0, 0.0, 0.0, -600.0]
  - [0.0, 0.0, -1.0, 587.415459]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 607
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.436415301413521e-06, sd_mm: 0.030409216483612864, p_planned: 0.9989926887582333}
- index: 2
  base_T_tcp:
  - [-0.4050400184334567, 0.20952684439974253, -0.8899669010380731, 685.4714357701064]
  - [0.9142989573806946, 0.09282167089100052, -0.3942607689658937, -205.1920923289087]
  - [0.0, -0.9733871988519723, -0.2291666666666667, 321.35903652083346]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1056
  aperture_step: 55
  entities:
    e2: {mean_mm: 3.130071758040611e-06, sd_mm: 0.048205831699177554, p_planned: 0.9904870302330555}
    e3: {mean_mm: 3.1611054578409677e-06, sd_mm: 0.04900321418362489, p_planned: 0.9892540384406153}
    e5: {mean_mm: 3.2990693811280986e-06, sd_mm: 0.04361263442824098, p_planned: 0.9958513830230797}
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
        setting: 1
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000563
        probability: 0.9989926887582333
        u95_mm: 0.06046488349366706
        tur: 6.6154100841341235
        predicted_cg: 0.864739458051132
        mean_mm: 2.436415301413521e-06
        sd_mm: 0.030837804865254424
        budget: {robot_repeatability: 0.0039744000095345506, robot_systematic: 0.019470504200438058, localisation: 0.02301790730237462,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.005123452261096427}
        shared_sd_mm: 0.02013331311262531
        independent_sd_mm: 0.023358508343139104
        process_sd_mm: 0.15
        false_reject_rate: 0.00800977305190157
        false_accept_rate: 0.00020948733628489095
        p_conforming: 0.9923240712844806
        p_accept: 0.9845852680158378
        part_form_uncorrected_mm: 0.007451999998409061
        corner_correction:
          neighbours: [e6]
          residual_mm: 0.005123452261096427
      e2:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9904870302330555
        u95_mm: 0.09639587160245157
        tur: 5.186944126217993
        predicted_cg: 0.6779735224313298
        mean_mm: 3.130071758040611e-06
        sd_mm: 0.04916612851456833
        budget: {robot_repeatability: 0.003186429590147081, robot_systematic: 0.01559583662994607, localisation: 0.04550185440106398,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.009669849298437436}
        shared_sd_mm: 0.018350370722207725
        independent_sd_mm: 0.045613288496540026
        process_sd_mm: 0.2
        false_reject_rate: 0.012861615758269114
        false_accept_rate: 0.00038112935582927427
        p_conforming: 0.987650665695188
        p_accept: 0.975329011685447
        part_form_uncorrected_mm: 0.04300291600823597
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.009669849298437436
      e3:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9892540384406153
        u95_mm: 0.10617694402232662
        tur: 4.709120276572108
        predicted_cg: 0.6153351303901898
        mean_mm: 3.1611054578409677e-06
        sd_mm: 0.05417102272739792
        budget: {robot_repeatability: 0.003211231097694353, robot_systematic: 0.01542951441129353, localisation: 0.04639970989038591,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.023090792651816256}
        shared_sd_mm: 0.027771471337642274
        independent_sd_mm: 0.04651069858725813
        process_sd_mm: 0.2
        false_reject_rate: 0.016235917597337814
        false_accept_rate: 0.0004104329298209337
        p_conforming: 0.987650665695188
        p_accept: 0.972025683801826
        part_form_uncorrected_mm: 0.04045053369657395
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.023090792651816256
      e4:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9955933379917441
        u95_mm: 0.08663571498359207
        tur: 4.617033518748659
        predicted_cg: 0.6034512937259453
        mean_mm: 2.426896955968229e-06
        sd_mm: 0.04419025519361504
        budget: {robot_repeatability: 0.004661367267393515, robot_systematic: 0.022806101180791998, localisation: 0.026296007330169475,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.02682260346607772}
        shared_sd_mm: 0.03520753197494773
        independent_sd_mm: 0.026705960875988987
        process_sd_mm: 0.15
        false_reject_rate: 0.016992786627293484
        false_accept_rate: 0.00024701688587475134
        p_conforming: 0.9923240712844806
        p_accept: 0.975708736961891
        part_form_uncorrected_mm: 0.07732530784987947
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.02682260346607772
      e5:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9958513830230797
        u95_mm: 0.1025147118766439
        tur: 4.877348732166859
        predicted_cg: 0.6373351772795541
        mean_mm: 3.2990693811280986e-06
        sd_mm: 0.05230110391147035
        budget: {robot_repeatability: 0.00404852409165406, robot_systematic: 0.018908610123457202, localisation: 0.0390913775002683,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.028867691133312435}
        shared_sd_mm: 0.03450911659502795
        independent_sd_mm: 0.039300462366099284
        process_sd_mm: 0.2
        false_reject_rate: 0.017423016860104838
        false_accept_rate: 0.0003818642985878783
        p_conforming: 0.987650665695188
        p_accept: 0.9708246757934749
        part_form_uncorrected_mm: 0.0495617435811897
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.028867691133312435
      e6:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9932495212025505
        u95_mm: 0.06368446889445573
        tur: 4.710724690146824
        predicted_cg: 0.615654578757677
        mean_mm: 1.2671250166128017e-06
        sd_mm: 0.032485748811221044
        budget: {robot_repeatability: 0.0023453329576747866, robot_systematic: 0.010979218981736838, localisation: 0.02530798279150924,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.016993706091348506}
        shared_sd_mm: 0.0202318881019065
        independent_sd_mm: 0.02541642342379595
        process_sd_mm: 0.075
        false_reject_rate: 0.0007304593112979602
        false_accept_rate: 3.637266767018785e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9992104152443092
        part_form_uncorrected_mm: 0.04350130466664171
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.016993706091348506
      e7:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9919043441754225
        u95_mm: 0.06653785106639168
        tur: 4.508711886421746
        predicted_cg: 0.5892601210306875
        mean_mm: 1.2689191330157818e-06
        sd_mm: 0.03394086802449413
        budget: {robot_repeatability: 0.0023718466938177528, robot_systematic: 0.01124719150401313, localisation: 0.025885313173609453,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.018703157773311153}
        shared_sd_mm: 0.021824468548427806
        independent_sd_mm: 0.02599375107280235
        process_sd_mm: 0.075
        false_reject_rate: 0.0008699793842096125
        false_accept_rate: 3.6943607854021464e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9990709610284751
        part_form_uncorrected_mm: 0.05259884183754315
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.018703157773311153
    false_reject_rate: 0.07102432015061833
    false_accept_rate: 0.001481567683010998
    p_conforming: 0.9485551331128859
  candidates: 8184
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        e4:
          neighbours:
          - {g: -0.3469814891397396, cad_mm: 200.0, setting: 2, entity: e3}
          - {g: 0.1491076033701688, cad_mm: 200.0, setting: 2, entity: e5}
          - {g: -0.20278834314717714, cad_mm: 75.0, setting: 0, entity: e6}
          - {g: -0.08714379522700709, cad_mm: 75.0, setting: 0, entity: e7}
          part_form_mm: 0.07732530784987947
          residual_mm: 0.02682260346607772
        e6:
          neighbours:
          - {g: -0.07954033552692862, cad_mm: 150.0, setting: 1, entity: e1}
          - {g: 0.08543570301000612, cad_mm: 200.0, setting: 2, entity: e2}
          - {g: -0.15653790124485586, cad_mm: 200.0, setting: 2, entity: e3}
          - {g: -0.1457362291184678, cad_mm: 150.0, setting: 0, entity: e4}
          part_form_mm: 0.04350130466664171
          residual_mm: 0.016993706091348506
        e7:
          neighbours:
          - {g: -0.10077845820433137, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: 0.25189886193643923, cad_mm: 200.0, setting: 2, entity: e5}
          part_form_mm: 0.05259884183754315
          residual_mm: 0.018703157773311153
      '1':
        e1:
          neighbours:
          - {g: 0.09935999997878749, cad_mm: 75.0, setting: 0, entity: e6}
          part_form_mm: 0.007451999998409061
          residual_mm: 0.005123452261096427
      '2':
        e2:
          neighbours:
          - {g: 0.28433910667066853, cad_mm: 150.0, setting: 1, entity: e1}
          - {g: 0.07321738058410449, cad_mm: 75.0, setting: 0, entity: e6}
          part_form_mm: 0.04300291600823597
          residual_mm: 0.009669849298437436
        e3:
          neighbours:
          - {g: -0.26492978371107556, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: -0.10068246644286141, cad_mm: 75.0, setting: 0, entity: e6}
          part_form_mm: 0.04045053369657395
          residual_mm: 0.023090792651816256
        e5:
          neighbours:
          - {g: 0.3204176770569263, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: 0.16129914346818006, cad_mm: 75.0, setting: 0, entity: e7}
          part_form_mm: 0.0495617435811897
          residual_mm: 0.028867691133312435
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9892540384406153
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.24239610762582842, -0.36421199459634473, 0.899218410621135, -12.902256580773717]
    - [-0.8324845590773594, 0.5540482460018933, -9.983329836384224e-17, 187.30902579240586]
    - [-0.4982103831772501, -0.7485854420801794, -0.43750000000000006, 522.3252952148813]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-0.17129790793285046, -1.5363538502927934, -2.181201427140463, -1.687857037100972, 0.6049068890254194, 0.7901631696882738]
    focus_distance_mm: 373.7153534724385
    image_distance_mm: 16.715652815891016
    f_number: 21.141453562938654
    source: sphere
    entities:
      e4: {image_mean_mm: 9.00900373660558e-08, image_sd_mm: 0.00130366041635399, object_per_image: 26.93857197669048, mse_mm2: 1.6995304892844732e-06,
        dL_mm: 0.003712149258933772, image_length_px: 1613.9779386667662, binding: focus, margin: -0.00901637362646909, sigma_px: 0.20006962095453945}
      e6: {image_mean_mm: 4.887134861880932e-08, image_sd_mm: 0.0010678288613593409, object_per_image: 25.92776856837378,
        mse_mm2: 1.1402584795403953e-06, dL_mm: 0.00289265155241642, image_length_px: 838.449725338092, binding: focus, margin: -0.006017216434146917,
        sigma_px: 0.20005909324185464}
      e7: {image_mean_mm: 4.788989277641039e-08, image_sd_mm: 0.0010689178295802291, object_per_image: 26.496595825347644,
        mse_mm2: 1.1425853286879496e-06, dL_mm: 0.002830552290353172, image_length_px: 820.4499392328028, binding: focus,
        margin: -0.0015546740355171097, sigma_px: 0.20023004714764178}
  - index: 1
    cam_T_part:
    - [0.0, -1.0, 0.0, 0.0]
    - [-1.0, 0.0, 0.0, 75.0]
    - [0.0, 0.0, -1.0, 527.415459]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-1.4391226556402652, -1.8395598488398281, -1.0050474256577764, -1.8677817058869153, 1.5707963267952374, -1.4391226556401893]
    focus_distance_mm: 377.2003352891869
    image_distance_mm: 16.708747957819693
    f_number: 8.0
    source: sphere
    entities:
      e1: {image_mean_mm: 1.0328841570481706e-07, image_sd_mm: 0.0012891561597051747, object_per_image: 23.5884661875, mse_mm2: 1.661923614774291e-06,
        dL_mm: 0.004239359999294809, image_length_px: 1843.1999996932916, binding: focus, margin: -0.14706032676600045, sigma_px: 0.20000094215607214}
  - index: 2
    cam_T_part:
    - [-0.4050400184334567, 0.9142989573806946, 0.0, -30.673892973050954]
    - [0.20952684439974253, 0.09282167089100052, -0.9733871988519723, 105.29688607873445]
    - [-0.8899669010380731, -0.3942607689658937, -0.2291666666666667, 895.0446350523005]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-0.041966996904120105, -2.6202378345563915, -0.35112863008901873, -3.055005360339294, 1.124916445375095,
      3.0288210554206874]
    focus_distance_mm: 619.9021207177814
    image_distance_mm: 16.423909754937977
    f_number: 21.141453562938654
    source: sphere
    entities:
      e2: {image_mean_mm: 6.714119075368685e-08, image_sd_mm: 0.001034032824723698, object_per_image: 46.619247036048925,
        mse_mm2: 1.0692238871140096e-06, dL_mm: 0.0026812959871132087, image_length_px: 1243.499588226442, binding: focus,
        margin: -0.09107386672107054, sigma_px: 0.20004594326021374}
      e3: {image_mean_mm: 6.650423679516134e-08, image_sd_mm: 0.0010309435744094533, object_per_image: 47.53239207266507,
        mse_mm2: 1.0628446580389534e-06, dL_mm: 0.002629785595660824, image_length_px: 1219.6107110311327, binding: focus,
        margin: -0.11413760018752214, sigma_px: 0.2000743900238544}
      e5: {image_mean_mm: 8.240229784632874e-08, image_sd_mm: 0.0010893318317513198, object_per_image: 40.036133303958366,
        mse_mm2: 1.1866438464568244e-06, dL_mm: 0.0031221796333573155, image_length_px: 1447.967366194728, binding: sensor,
        margin: -0.0005231399502440581, sigma_px: 0.2001219632804456}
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
  tour_cost: 7.951487988751788
  motion:
    model_digest: sha256:b6d05e4046cf7350ab32ac7e11941e72
    robot_model: ur5e
    clearance_mm: 5.0
    home_joints_rad: [-1.5652934590182306, -1.8263206506219856, -1.3002297116536055, -1.5858386035068186, 1.570798980344513,
      0.005502867776685516]
    moves:
    - to: 0
      from: [home, 2]
      strategy: direct
      via: []
      min_clearance_mm: 100.505133889479
      nearest: [upper_arm, table]
      samples: 83
    - to: 1
      from: [0]
      strategy: direct
      via: []
      min_clearance_mm: 100.50225832191069
      nearest: [upper_arm, table]
      samples: 50
    - to: 2
      from: [1]
      strategy: direct
      via: []
      min_clearance_mm: 100.50000357083411
      nearest: [upper_arm, table]
      samples: 79
    settings:
    - index: 0
      branches: 8
      free_branches: 3
      clearance_mm: 100.53677117411752
      nearest: [upper_arm, table]
      limit_margin_rad: 4.101983880094432
    - index: 1
      branches: 4
      free_branches: 4
      clearance_mm: 101.32368500742973
      nearest: [upper_arm, table]
      limit_margin_rad: 4.415403601272128
    - index: 2
      branches: 8
      free_branches: 3
      clearance_mm: 100.50255699859252
      nearest: [upper_arm, table]
      limit_margin_rad: 3.37212966514633
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:8c00ef5b3ce232556c2c8b14e44a4d4792b163214a7fe297c515075dbed8d8fb
