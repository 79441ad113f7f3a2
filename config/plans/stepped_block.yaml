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
  - [-0.9720304269490434, 0.024464057634466446, -0.23357730833562992, 235.4139480416537]
  - [0.23485495329087785, 0.10125316947385869, -0.9667424406667154, 91.1528688325554]
  - [0.0, -0.994559855190001, -0.10416666666666667, 137.61932302083332]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 959
  aperture_step: 32
  entities:
    e4: {mean_mm: 2.366308587889544e-06, sd_mm: 0.03680299502529532, p_planned: 0.9934157252602279}
    e7: {mean_mm: 1.2072127989995318e-06, sd_mm: 0.03341506124568518, p_planned: 0.9751995490966995}
- index: 1
  base_T_tcp:
  - [1.0, -1.1102230246251565e-16, 1.239771885212933e-16, 19.999999999999908]
  - [-1.1102230246251565e-16, -1.0, 0.0, -390.0]
  - [1.239771885212933e-16, -1.376423292246335e-32, -1.0, 822.748523]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1083
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.478151545349511e-06, sd_mm: 0.039570919482108474, p_planned: 0.9885211385247671}
    e5: {mean_mm: 3.27804753612333e-06, sd_mm: 0.04460722845310323, p_planned: 0.9949250330602569}
- index: 2
  base_T_tcp:
  - [0.002726621360868514, 0.03782084411921599, -0.9992808160302411, 531.7653647626737]
  - [0.9998245166210062, 0.01841749613872054, 0.0034251714630775254, -386.83711763998923]
  - [0.018533793446721125, -0.9991147980017563, -0.03776398965130798, 109.34173752900341]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 802
  aperture_step: 32
  entities:
    e2: {mean_mm: 3.295142994540263e-06, sd_mm: 0.035414241761631424, p_planned: 0.9995838956266931}
    e3: {mean_mm: 3.243009498303998e-06, sd_mm: 0.035367264224398925, p_planned: 0.9995912078955637}
    e6: {mean_mm: 1.2503124728302624e-06, sd_mm: 0.028769367975820463, p_planned: 0.9908644482814717}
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
        requirement_mm: 0.10000000000000565
        probability: 0.9885211385247671
        u95_mm: 0.07756593733845508
        tur: 5.1569028071512895
        predicted_cg: 0.6738955533665978
        mean_mm: 2.478151545349511e-06
        sd_mm: 0.03957091945991823
        budget: {robot_repeatability: 0.00285219298898807, robot_systematic: 0.012694762614318744, localisation: 0.03737065244577619,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 3.7216896231484496e-13}
        shared_sd_mm: 0.012694762614318744
        independent_sd_mm: 0.03747933656122305
        process_sd_mm: 0.15
        false_reject_rate: 0.009323763107978836
        false_accept_rate: 0.00026630797827958106
        p_conforming: 0.9923240712844806
        p_accept: 0.9833381846957587
      e2:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9995838956266931
        u95_mm: 0.06999349984057676
        tur: 7.1435204860286055
        predicted_cg: 0.9337399870916377
        mean_mm: 3.295142994540263e-06
        sd_mm: 0.03569873176060306
        budget: {robot_repeatability: 0.004535587214315347, robot_systematic: 0.021930170811217, localisation: 0.027434732982741728,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.004497880866956963}
        shared_sd_mm: 0.022386677379693746
        independent_sd_mm: 0.027807123641487942
        process_sd_mm: 0.2
        false_reject_rate: 0.009646143219821967
        false_accept_rate: 0.00028169504939014003
        p_conforming: 0.987650665695188
        p_accept: 0.9784053409721298
        part_form_uncorrected_mm: 0.017024787951040274
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.004497880866956963
      e3:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9995912078955637
        u95_mm: 0.07035564189967733
        tur: 7.106750595964545
        predicted_cg: 0.9286289279742383
        mean_mm: 3.243009498303998e-06
        sd_mm: 0.03589521317847429
        budget: {robot_repeatability: 0.004426200639885277, robot_systematic: 0.021658200049245693, localisation: 0.02760750794442919,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.006133755191457069}
        shared_sd_mm: 0.02251001070905726
        independent_sd_mm: 0.027960074159526862
        process_sd_mm: 0.2
        false_reject_rate: 0.009719438835023275
        false_accept_rate: 0.0002830418262831431
        p_conforming: 0.987650665695188
        p_accept: 0.9783342972858766
        part_form_uncorrected_mm: 0.017083805586379862
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.006133755191457069
      e4:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9934157252602279
        u95_mm: 0.0737701036590117
        tur: 5.4222507514551435
        predicted_cg: 0.7087842745774608
        mean_mm: 2.366308587889544e-06
        sd_mm: 0.03762310709074903
        budget: {robot_repeatability: 0.002857496426133041, robot_systematic: 0.01399528875161686, localisation: 0.033917945818338485,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.007812665714065097}
        shared_sd_mm: 0.01602828290244659
        independent_sd_mm: 0.03403810121556589
        process_sd_mm: 0.15
        false_reject_rate: 0.009120974410333212
        false_accept_rate: 0.00025693934946416537
        p_conforming: 0.9923240712844806
        p_accept: 0.9835300481730016
        part_form_uncorrected_mm: 0.03930755846137938
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.007812665714065097
      e5:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9949250330602569
        u95_mm: 0.08761283682051704
        tur: 5.706926269540798
        predicted_cg: 0.746028020046876
        mean_mm: 3.27804753612333e-06
        sd_mm: 0.04468107421922151
        budget: {robot_repeatability: 0.0032480343228215034, robot_systematic: 0.01482886435957324, localisation: 0.04194472413056199,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0025677939632656336}
        shared_sd_mm: 0.015049544313114763
        independent_sd_mm: 0.04207029366846844
        process_sd_mm: 0.2
        false_reject_rate: 0.011007257002217871
        false_accept_rate: 0.0003512763363049304
        p_conforming: 0.987650665695188
        p_accept: 0.9771306173257743
        part_form_uncorrected_mm: 0.005678619542932291
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.0025677939632656336
      e6:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9908644482814717
        u95_mm: 0.056630106336294304
        tur: 5.297535523215672
        predicted_cg: 0.6923678688685692
        mean_mm: 1.2503124728302624e-06
        sd_mm: 0.028886378035830777
        budget: {robot_repeatability: 0.001784362793012, robot_systematic: 0.008367116771546787, localisation: 0.027467871043598057,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0025973645711391737}
        shared_sd_mm: 0.008760990000228772
        independent_sd_mm: 0.027525767750324753
        process_sd_mm: 0.075
        false_reject_rate: 0.0003574215860487187
        false_accept_rate: 3.5293154609992884e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9995833215882788
        part_form_uncorrected_mm: 0.008837161122405408
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.0025973645711391737
      e7:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9751995490966995
        u95_mm: 0.06566387721761022
        tur: 4.568721993156137
        predicted_cg: 0.5969741324670321
        mean_mm: 1.2072127989995318e-06
        sd_mm: 0.03350228914835686
        budget: {robot_repeatability: 0.0015016455346816811, robot_systematic: 0.007090716051566024, localisation: 0.03261952060125096,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0024160009289957937}
        shared_sd_mm: 0.007491015592884893
        independent_sd_mm: 0.032654066570142
        process_sd_mm: 0.075
        false_reject_rate: 0.0005047595349468822
        false_accept_rate: 3.844549797469061e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9994363081278062
        part_form_uncorrected_mm: 0.010700934444338974
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.0024160009289957937
    false_reject_rate: 0.048695362337241144
    false_accept_rate: 0.0013332163121794194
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
          - {g: -0.19027861774994, cad_mm: 200.0, setting: 2, entity: e3}
          - {g: 0.04856118720653056, cad_mm: 200.0, setting: 1, entity: e5}
          - {g: -0.020502554263628948, cad_mm: 75.0, setting: 2, entity: e6}
          - {g: -0.005232476389949169, cad_mm: 75.0, setting: 0, entity: e7}
          part_form_mm: 0.03930755846137938
          residual_mm: 0.007812665714065097
        e7:
          neighbours:
          - {g: -0.005242618673406695, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: 0.053360000080715494, cad_mm: 200.0, setting: 1, entity: e5}
          part_form_mm: 0.010700934444338974
          residual_mm: 0.0024160009289957937
      '1':
        e5:
          neighbours:
          - {g: -0.015136286185650428, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: 0.0693997231179357, cad_mm: 75.0, setting: 0, entity: e7}
          part_form_mm: 0.005678619542932291
          residual_mm: 0.0025677939632656336
      '2':
        e2:
          neighbours:
          - {g: 0.11337074837575645, cad_mm: 150.0, setting: 1, entity: e1}
          - {g: -0.010770796434859963, cad_mm: 75.0, setting: 2, entity: e6}
          part_form_mm: 0.017024787951040274
          residual_mm: 0.004497880866956963
        e3:
          neighbours:
          - {g: -0.11382034997727726, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: -0.008080613418425961, cad_mm: 75.0, setting: 2, entity: e6}
          part_form_mm: 0.017083805586379862
          residual_mm: 0.006133755191457069
        e6:
          neighbours:
          - {g: 0.04513974378284046, cad_mm: 150.0, setting: 1, entity: e1}
          - {g: -0.01032743429263405, cad_mm: 200.0, setting: 2, entity: e2}
          - {g: -0.007717382921551034, cad_mm: 200.0, setting: 2, entity: e3}
          - {g: -0.03373158113152312, cad_mm: 150.0, setting: 0, entity: e4}
          part_form_mm: 0.008837161122405408
          residual_mm: 0.0025973645711391737
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9751995490966995
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.9720304269490434, 0.23485495329087785, 0.0, 218.70684606353475]
    - [0.024464057634466446, 0.10125316947385869, -0.994559855190001, 69.08757617149512]
    - [-0.23357730833562992, -0.9667424406667154, -0.10416666666666667, 601.5128953755167]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.0575012220955706, -2.428412077262205, -2.3358152470630187, 1.7310709273622376, -1.296112361826292, -0.02951979872969801]
    focus_distance_mm: 540.4551201011378
    image_distance_mm: 16.48812565687343
    f_number: 8.0
    source: sphere
    entities:
      e4: {image_mean_mm: 6.810046025210407e-08, image_sd_mm: 0.001059160632178502, object_per_image: 34.74732151779302, mse_mm2: 1.1218212493944369e-06,
        dL_mm: 0.0028779196678166623, image_length_px: 1251.2694207897825, binding: focus, margin: -0.12266047338343583, sigma_px: 0.20006638105056374}
      e7: {image_mean_mm: 3.613828423320153e-08, image_sd_mm: 0.001000290074763262, object_per_image: 33.40537119054541, mse_mm2: 1.000580234975868e-06,
        dL_mm: 0.0022451479306186254, image_length_px: 650.76751612134, binding: focus, margin: -0.248151752150535, sigma_px: 0.20013690495348924}
  - index: 1
    cam_T_part:
    - [1.0, -1.1102230246251565e-16, 1.239771885212933e-16, -150.0]
    - [-1.1102230246251565e-16, -1.0, -1.376423292246335e-32, 100.00000000000001]
    - [1.239771885212933e-16, 0.0, -1.0, 762.748523]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-1.1712102812873693, -2.0717255027918107, 0.3389390276129749, -2.979602505205854, 1.5707963267948966, -2.742006608082266]
    focus_distance_mm: 647.2216308281882
    image_distance_mm: 16.405562780958753
    f_number: 8.0
    source: sphere
    entities:
      e1: {image_mean_mm: 6.470913145814662e-08, image_sd_mm: 0.00103327007401654, object_per_image: 38.2967826875, mse_mm2: 1.0676470500454179e-06,
        dL_mm: 0.0026111854046853254, image_length_px: 1135.298002037034, binding: focus, margin: -0.3942237117011837, sigma_px: 0.20000198077258122}
      e5: {image_mean_mm: 7.626153866414524e-08, image_sd_mm: 0.0010377567255780958, object_per_image: 42.9842826875, mse_mm2: 1.0769390272983934e-06,
        dL_mm: 0.0029080396876402415, image_length_px: 1348.65608702159, binding: focus, margin: -0.49808734003008115, sigma_px: 0.20000164410175506}
  - index: 2
    cam_T_part:
    - [0.002726621360868514, 0.9998245166210062, 0.018533793446721125, -106.97567974674041]
    - [0.03782084411921599, 0.01841749613872054, -0.9991147980017563, 82.31642131274134]
    - [-0.9992808160302411, 0.0034251714630775254, -0.03776398965130798, 605.0652634043876]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-0.3691645156564034, 2.5422966292422506, 0.8326960128567586, -0.19295461283725146, -1.2053325955149254, -0.03300943243096821]
    focus_distance_mm: 450.9493670886076
    image_distance_mm: 16.588574255696866
    f_number: 8.0
    source: default:e3
    entities:
      e2: {image_mean_mm: 1.1720320376490653e-07, image_sd_mm: 0.0012596304925902764, object_per_image: 28.114786018561965,
        mse_mm2: 1.586668991599813e-06, dL_mm: 0.0044460590920901814, image_length_px: 2061.9404485056352, binding: focus,
        margin: -0.20667562309441279, sigma_px: 0.20000085961607741}
      e3: {image_mean_mm: 1.1462716227634571e-07, image_sd_mm: 0.0012500885790315212, object_per_image: 28.291806530861148,
        mse_mm2: 1.5627214685644344e-06, dL_mm: 0.004418240307972041, image_length_px: 2049.0389834073667, binding: focus,
        margin: -0.20938059597444864, sigma_px: 0.20000112259544325}
      e6: {image_mean_mm: 4.441837561739688e-08, image_sd_mm: 0.0010220553827895657, object_per_image: 28.148541126311823,
        mse_mm2: 1.0445972074621177e-06, dL_mm: 0.0026644364858359883, image_length_px: 772.3004306770974, binding: focus,
        margin: -0.19604113391606462, sigma_px: 0.20000231177868136}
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
  tour_cost: 14.295404271106609
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:f83923fee2643e703d957bb22a8e868b1fa03eddfb0aa510bc8908d5e14b1827
