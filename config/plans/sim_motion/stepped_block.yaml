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
  - [-0.3548254132038036, -0.9320324238132276, -0.07358319852785827, 75.02172801682183]
  - [-0.912615081650452, 0.3623748900804803, -0.18925684078336177, -358.483476836595]
  - [0.20305821551685357, -2.2543990620610807e-17, -0.9791666666666666, 807.1704287708333]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1054
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.4805287125714226e-06, sd_mm: 0.041347706793700985, p_planned: 0.984441183819643}
    e2: {mean_mm: 3.1569062122853797e-06, sd_mm: 0.04171397590914447, p_planned: 0.9972698916173135}
- index: 1
  base_T_tcp:
  - [-1.1102230246251565e-16, -1.0, 0.0, 95.0]
  - [-0.8660254037844384, 9.614813431917817e-17, -0.5000000000000004, -182.04761649999963]
  - [0.5000000000000004, -5.551115123125788e-17, -0.8660254037844384, 798.9147633665118]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1146
  aperture_step: 32
  entities:
    e3: {mean_mm: 3.2632407753795798e-06, sd_mm: 0.05068456540524813, p_planned: 0.986378243991133}
    e5: {mean_mm: 3.263240771351175e-06, sd_mm: 0.05068433250753805, p_planned: 0.9863786756007324}
- index: 2
  base_T_tcp:
  - [-0.9720304269490434, 0.024464057634466446, -0.23357730833562992, 235.4139480416537]
  - [0.23485495329087785, 0.10125316947385869, -0.9667424406667154, -18.8471311674446]
  - [0.0, -0.994559855190001, -0.10416666666666667, 137.61932302083332]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 959
  aperture_step: 32
  entities:
    e4: {mean_mm: 2.366308587889544e-06, sd_mm: 0.03680299502529532, p_planned: 0.9934157252602279}
    e6: {mean_mm: 1.2031021675732963e-06, sd_mm: 0.03448671702056702, p_planned: 0.9703511705389268}
    e7: {mean_mm: 1.2072127989995318e-06, sd_mm: 0.03341506124568518, p_planned: 0.9751995490966995}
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
        probability: 0.984441183819643
        u95_mm: 0.08111832712618115
        tur: 4.931068158959839
        predicted_cg: 0.6445320856167471
        mean_mm: 2.4805287125714226e-06
        sd_mm: 0.041373683733913064
        budget: {robot_repeatability: 0.00276291746742236, robot_systematic: 0.0121833275706677, localisation: 0.039415297432689296,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0014658957604549963}
        shared_sd_mm: 0.012271198844233258
        independent_sd_mm: 0.03951201569952045
        process_sd_mm: 0.15
        false_reject_rate: 0.009890356102567515
        false_accept_rate: 0.0002751561329234699
        p_conforming: 0.9923240712844806
        p_accept: 0.982784788983251
        part_form_uncorrected_mm: 0.0039573107318697865
        corner_correction:
          neighbours: [e2, e6]
          residual_mm: 0.0014658957604549963
      e2:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9972698916173135
        u95_mm: 0.08287447551179546
        tur: 6.033220686010078
        predicted_cg: 0.7883667962865891
        mean_mm: 3.1569062122853797e-06
        sd_mm: 0.042281503343801305
        budget: {robot_repeatability: 0.003314982220550483, robot_systematic: 0.016217224450144993, localisation: 0.038289271447239585,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0069043277053264076}
        shared_sd_mm: 0.017625779697049385
        independent_sd_mm: 0.03843250466835284
        process_sd_mm: 0.2
        false_reject_rate: 0.010589696677057628
        false_accept_rate: 0.0003364675847079273
        p_conforming: 0.987650665695188
        p_accept: 0.9775282123072897
        part_form_uncorrected_mm: 0.014524011145593988
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.0069043277053264076
      e3:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.986378243991133
        u95_mm: 0.1014152943602892
        tur: 4.93022283427679
        predicted_cg: 0.6442319021513341
        mean_mm: 3.2632407753795798e-06
        sd_mm: 0.05174120254216024
        budget: {robot_repeatability: 0.003854025489638919, robot_systematic: 0.017185825203722867, localisation: 0.04752598307060862,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.010403214564420437}
        shared_sd_mm: 0.02008928722494369
        independent_sd_mm: 0.04768199428822754
        process_sd_mm: 0.2
        false_reject_rate: 0.013985947370583993
        false_accept_rate: 0.0003975645748256636
        p_conforming: 0.987650665695188
        p_accept: 0.9742350000390785
        part_form_uncorrected_mm: 0.021910560253501944
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.010403214564420437
      e4:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9934157252602279
        u95_mm: 0.07524268212145634
        tur: 5.3161315987423485
        predicted_cg: 0.6949015993182036
        mean_mm: 2.366308587889544e-06
        sd_mm: 0.038374737794286885
        budget: {robot_repeatability: 0.002857496426133041, robot_systematic: 0.01399528875161686, localisation: 0.033917945818338485,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.010870145315405335}
        shared_sd_mm: 0.017720839890342725
        independent_sd_mm: 0.03403810121556589
        process_sd_mm: 0.15
        false_reject_rate: 0.009623883613752486
        false_accept_rate: 0.0002606152770187748
        p_conforming: 0.9923240712844806
        p_accept: 0.9830346751923326
        part_form_uncorrected_mm: 0.03930755846137938
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.010870145315405335
      e5:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9863786756007324
        u95_mm: 0.10131657781534373
        tur: 4.935026535452901
        predicted_cg: 0.6448625049517439
        mean_mm: 3.263240771351175e-06
        sd_mm: 0.05169060548159444
        budget: {robot_repeatability: 0.0038540254896393456, robot_systematic: 0.017185825203726614, localisation: 0.04752573469440977,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.010149735779939365}
        shared_sd_mm: 0.019959201495441302
        independent_sd_mm: 0.047681746724697646
        process_sd_mm: 0.2
        false_reject_rate: 0.013949393949012855
        false_accept_rate: 0.00039722263108237985
        p_conforming: 0.987650665695188
        p_accept: 0.9742707601064834
        part_form_uncorrected_mm: 0.0219105602524367
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.010149735779939365
      e6:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9703511705389268
        u95_mm: 0.0678456767004654
        tur: 4.421799804937933
        predicted_cg: 0.577947046884597
        mean_mm: 1.2031021675732963e-06
        sd_mm: 0.03460524646299222
        budget: {robot_repeatability: 0.0014551167686193123, robot_systematic: 0.006853333103317384, localisation: 0.03376756004010355,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0028617184115658396}
        shared_sd_mm: 0.0074268167401734635
        independent_sd_mm: 0.03379889755409657
        process_sd_mm: 0.075
        false_reject_rate: 0.0005506921720067241
        false_accept_rate: 3.915783307389425e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9993904496092203
        part_form_uncorrected_mm: 0.010287218562284048
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.0028617184115658396
      e7:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9751995490966995
        u95_mm: 0.06574934973396208
        tur: 4.562782768405668
        predicted_cg: 0.5961980668959956
        mean_mm: 1.2072127989995318e-06
        sd_mm: 0.03354589877173976
        budget: {robot_repeatability: 0.0015016455346816811, robot_systematic: 0.007090716051566024, localisation: 0.03261952060125096,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0029598997808388773}
        shared_sd_mm: 0.007683700985628351
        independent_sd_mm: 0.032654066570142
        process_sd_mm: 0.075
        false_reject_rate: 0.0005083404901860748
        false_accept_rate: 3.848645536396706e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9994327314932205
        part_form_uncorrected_mm: 0.010700934444338974
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.0029598997808388773
    false_reject_rate: 0.05771531490904447
    false_accept_rate: 0.0015325429508438182
    p_conforming: 0.9485551331128859
  candidates: 8184
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        e1:
          neighbours:
          - {g: 0.014167157459610277, cad_mm: 200.0, setting: 0, entity: e2}
          - {g: -0.03683470394832965, cad_mm: 75.0, setting: 2, entity: e6}
          part_form_mm: 0.0039573107318697865
          residual_mm: 0.0014658957604549963
        e2:
          neighbours:
          - {g: 0.016147400142739462, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: 0.19094165847842712, cad_mm: 75.0, setting: 2, entity: e6}
          part_form_mm: 0.014524011145593988
          residual_mm: 0.0069043277053264076
      '1':
        e3:
          neighbours:
          - {g: -0.03182398934221267, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: -0.2851231029027881, cad_mm: 75.0, setting: 2, entity: e6}
          part_form_mm: 0.021910560253501944
          residual_mm: 0.010403214564420437
        e5:
          neighbours:
          - {g: -0.0318239893096166, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: 0.2851231029027881, cad_mm: 75.0, setting: 2, entity: e7}
          part_form_mm: 0.0219105602524367
          residual_mm: 0.010149735779939365
      '2':
        e4:
          neighbours:
          - {g: -0.19027861774994, cad_mm: 200.0, setting: 1, entity: e3}
          - {g: 0.04856118720653056, cad_mm: 200.0, setting: 1, entity: e5}
          - {g: -0.020502554263628948, cad_mm: 75.0, setting: 2, entity: e6}
          - {g: -0.005232476389949169, cad_mm: 75.0, setting: 2, entity: e7}
          part_form_mm: 0.03930755846137938
          residual_mm: 0.010870145315405335
        e6:
          neighbours:
          - {g: 0.005970175088521044, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: -0.01550793341209555, cad_mm: 200.0, setting: 0, entity: e2}
          - {g: -0.04692109196416271, cad_mm: 200.0, setting: 1, entity: e3}
          - {g: -0.01806347286289757, cad_mm: 150.0, setting: 2, entity: e4}
          part_form_mm: 0.010287218562284048
          residual_mm: 0.0028617184115658396
        e7:
          neighbours:
          - {g: -0.005242618673406695, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: 0.053360000080715494, cad_mm: 200.0, setting: 1, entity: e5}
          part_form_mm: 0.010700934444338974
          residual_mm: 0.0029598997808388773
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9703511705389268
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.3548254132038036, -0.912615081650452, 0.20305821551685357, 129.25595398185175]
    - [-0.9320324238132276, 0.3623748900804803, -2.2543990620610807e-17, 103.56737456393611]
    - [-0.07358319852785827, -0.18925684078336177, -0.9791666666666666, 791.1491868575149]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-0.9415756775431837, -1.5222851222818539, -0.7218728544299413, -2.3566553605754628, 1.3990822415068138, -0.5803740292855128]
    focus_distance_mm: 617.9699146225776
    image_distance_mm: 16.42527042262653
    f_number: 8.0
    source: sphere
    entities:
      e1: {image_mean_mm: 6.141129926654349e-08, image_sd_mm: 0.0010236593444874918, object_per_image: 40.39205719789746,
        mse_mm2: 1.047878457327909e-06, dL_mm: 0.0024757342640426587, image_length_px: 1076.406201757617, binding: focus,
        margin: -0.3672442579642359, sigma_px: 0.20000218604170933}
      e2: {image_mean_mm: 8.045498225567054e-08, image_sd_mm: 0.0010630968948406316, object_per_image: 39.23816926903713,
        mse_mm2: 1.130175014292797e-06, dL_mm: 0.0031856736012053177, image_length_px: 1477.4138440372801, binding: focus,
        margin: -0.19427017798931046, sigma_px: 0.20000197006783182}
  - index: 1
    cam_T_part:
    - [-1.1102230246251565e-16, -0.8660254037844384, 0.5000000000000004, -37.50000000000003]
    - [-1.0, 9.614813431917817e-17, -5.551115123125788e-17, 225.0]
    - [0.0, -0.5000000000000004, -0.8660254037844384, 840.8566722838328]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.011164714078483906, -1.098954262426149, -0.968832547585618, -2.6510478978651615, 1.0472335340457188, 0.012891722810294402]
    focus_distance_mm: 721.4048410061698
    image_distance_mm: 16.36291216776291
    f_number: 8.0
    source: sphere
    entities:
      e3: {image_mean_mm: 6.70022631113656e-08, image_sd_mm: 0.0010406772961987867, object_per_image: 48.70344110549956, mse_mm2: 1.0830092393129204e-06,
        dL_mm: 0.0025665537621710763, image_length_px: 1190.2858027460318, binding: focus, margin: -0.04607132606343612, sigma_px: 0.20000339558181116}
      e5: {image_mean_mm: 6.700226302865266e-08, image_sd_mm: 0.0010406725142428348, object_per_image: 48.70344110549956,
        mse_mm2: 1.0829992863898065e-06, dL_mm: 0.0025665537621710763, image_length_px: 1190.2858027460318, binding: focus,
        margin: -0.04607132606343612, sigma_px: 0.2000023503412934}
  - index: 2
    cam_T_part:
    - [-0.9720304269490434, 0.23485495329087785, 0.0, 218.70684606353475]
    - [0.024464057634466446, 0.10125316947385869, -0.994559855190001, 69.08757617149512]
    - [-0.23357730833562992, -0.9667424406667154, -0.10416666666666667, 601.5128953755167]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.8071773662092863, -1.6338609611009574, -2.5550787203546492, -1.9736869701252406, 1.0474061246334727, 3.0811153006173204]
    focus_distance_mm: 540.4551201011378
    image_distance_mm: 16.48812565687343
    f_number: 8.0
    source: sphere
    entities:
      e4: {image_mean_mm: 6.810046025210407e-08, image_sd_mm: 0.001059160632178502, object_per_image: 34.74732151779302, mse_mm2: 1.1218212493944369e-06,
        dL_mm: 0.0028779196678166623, image_length_px: 1251.2694207897825, binding: focus, margin: -0.12266047338343583, sigma_px: 0.20006638105056374}
      e6: {image_mean_mm: 3.4770339789082776e-08, image_sd_mm: 0.00099668581882262, object_per_image: 34.601392303650925,
        mse_mm2: 9.93382622651093e-07, dL_mm: 0.0021675428359016215, image_length_px: 628.2732857685853, binding: focus, margin: -0.27919119715711305,
        sigma_px: 0.20001935080850608}
      e7: {image_mean_mm: 3.613828423320153e-08, image_sd_mm: 0.001000290074763262, object_per_image: 33.40537119054541, mse_mm2: 1.000580234975868e-06,
        dL_mm: 0.0022451479306186254, image_length_px: 650.76751612134, binding: focus, margin: -0.248151752150535, sigma_px: 0.20013690495348924}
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
  tour_cost: 7.0934991469810935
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
      min_clearance_mm: 57.20129846688745
      nearest: [cable, table]
      samples: 131
    - to: 1
      from: [0]
      strategy: direct
      via: []
      min_clearance_mm: 100.57293913998143
      nearest: [upper_arm, table]
      samples: 22
    - to: 2
      from: [1]
      strategy: direct
      via: []
      min_clearance_mm: 57.20129846688745
      nearest: [cable, table]
      samples: 106
    settings:
    - index: 0
      branches: 4
      free_branches: 4
      clearance_mm: 100.94460339241232
      nearest: [upper_arm, table]
      limit_margin_rad: 4.668586832271249
    - index: 1
      branches: 8
      free_branches: 6
      clearance_mm: 100.5230795817157
      nearest: [upper_arm, table]
      limit_margin_rad: 4.418602440075074
    - index: 2
      branches: 8
      free_branches: 3
      clearance_mm: 57.201295184873445
      nearest: [cable, table]
      limit_margin_rad: 3.246594413721123
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:d026decb142c632a1271ff38e521b5e808c4ef5144c26ad239028b1451d9591e
