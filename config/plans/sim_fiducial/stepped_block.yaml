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
  - [-0.9320324238132276, 0.3548254132038035, -0.07358319852785827, -22.81357144124875]
  - [0.3623748900804802, 0.912615081650452, -0.18925684078336177, -407.2161321198559]
  - [0.0, -0.20305821551685357, -0.9791666666666666, 578.3026369375]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 607
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.4362193428437195e-06, sd_mm: 0.03049398691718425, p_planned: 0.9989594797597544}
- index: 1
  base_T_tcp:
  - [-0.14578576147309016, 0.025540314646390117, 0.9889864529302081, -474.7180073675696]
  - [-0.003724629219265165, -0.9996737929583647, 0.02526726754945231, -534.6404126427677]
  - [0.9893091725486479, -6.057771557644091e-17, 0.14583333333332865, 35.77271074195596]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 780
  aperture_step: 32
  entities:
    e6: {mean_mm: 1.1906098955186824e-06, sd_mm: 0.02858652510712696, p_planned: 0.9912997608694818}
- index: 2
  base_T_tcp:
  - [-0.9320324238132562, 0.3548254132037317, -0.07358319852784236, 255.4789764568768]
  - [0.36237489008040663, 0.9126150816504806, -0.18925684078336508, -298.1441629221982]
  - [0.0, -0.20305821551685088, -0.9791666666666672, 724.5168804946062]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1039
  aperture_step: 32
  entities:
    e4: {mean_mm: 2.5100000118431568e-06, sd_mm: 0.04082230313284874, p_planned: 0.9857327226804582}
    e5: {mean_mm: 3.1969786897339207e-06, sd_mm: 0.040722797725308214, p_planned: 0.9978560677722259}
- index: 3
  base_T_tcp:
  - [-0.5612427310765823, -0.06682285262856677, -0.8249492730951886, 634.6284344616273]
  - [-0.03758785460356872, 0.9977648552472577, -0.05524895310972082, -358.8826508171838]
  - [0.8267972847076848, -9.179293821800325e-17, -0.5624999999999999, 391.81159425]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1039
  aperture_step: 32
  entities:
    e2: {mean_mm: 3.3569072307342354e-06, sd_mm: 0.039918398277635436, p_planned: 0.9982706938416696}
    e3: {mean_mm: 3.208458003351888e-06, sd_mm: 0.04156630927419632, p_planned: 0.9973637121331784}
- index: 4
  base_T_tcp:
  - [-0.6941025777275481, -0.07498709463562599, -0.7159598782264832, 473.44058217115327]
  - [0.7198761085019929, -0.07230235184662126, -0.6903265591917164, -50.45426919921796]
  - [0.0, -0.9945598551900007, 0.10416666666666907, 38.85380229182495]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 821
  aperture_step: 32
  entities:
    e7: {mean_mm: 1.277266271343974e-06, sd_mm: 0.029199311364614653, p_planned: 0.9897876118985224}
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
        probability: 0.9989594797597544
        u95_mm: 0.04772305593363304
        tur: 8.3816929191682
        predicted_cg: 1.0955521535984163
        mean_mm: 2.4362193428437195e-06
        sd_mm: 0.02434084637511612
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.023075554995340718, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.002122111947902388, fiducial_pose: 0.007449309014571742}
        shared_sd_mm: 0.002122111947902388
        independent_sd_mm: 0.024248163706507214
        process_sd_mm: 0.15
        false_reject_rate: 0.004374580543987109
        false_accept_rate: 0.0001761040567885249
        p_conforming: 0.9923240712844806
        p_accept: 0.9881591737656981
        part_form_uncorrected_mm: 0.005197439773611594
        corner_correction:
          neighbours: [e2, e6]
          residual_mm: 0.002122111947902388
      e2:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9982706938416696
        u95_mm: 0.0710816591891823
        tur: 7.034163322908105
        predicted_cg: 0.9192092582145475
        mean_mm: 3.3569072307342354e-06
        sd_mm: 0.03626305222173164
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.035697696337276826, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.002759661275507912, fiducial_pose: 0.005750452355430042}
        shared_sd_mm: 0.002759661275507912
        independent_sd_mm: 0.03615789299835512
        process_sd_mm: 0.2
        false_reject_rate: 0.00772981678918229
        false_accept_rate: 0.0002875152432881282
        p_conforming: 0.987650665695188
        p_accept: 0.9803038222409384
        part_form_uncorrected_mm: 0.01518737467409593
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.002759661275507912
      e3:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9973637121331784
        u95_mm: 0.07641909266083595
        tur: 6.542867529441961
        predicted_cg: 0.8552985659932759
        mean_mm: 3.208458003351888e-06
        sd_mm: 0.03897274549340866
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03827000566313821, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.004504815925477311, fiducial_pose: 0.005829939220518532}
        shared_sd_mm: 0.004504815925477311
        independent_sd_mm: 0.03871151669428067
        process_sd_mm: 0.2
        false_reject_rate: 0.008547245960082448
        false_accept_rate: 0.0003068670945492331
        p_conforming: 0.987650665695188
        p_accept: 0.9795158396274013
        part_form_uncorrected_mm: 0.013978003045637896
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.004504815925477311
      e4:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000565
        probability: 0.9857327226804582
        u95_mm: 0.08563697443106529
        tur: 4.670879636482088
        predicted_cg: 0.6103493116086472
        mean_mm: 2.5100000118431568e-06
        sd_mm: 0.04369082779234
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.038667411688472916, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.006708258983469989, fiducial_pose: 0.019202056345734207}
        shared_sd_mm: 0.006708258983469989
        independent_sd_mm: 0.04317276565834766
        process_sd_mm: 0.15
        false_reject_rate: 0.010281229341440178
        false_accept_rate: 0.00028376664202458103
        p_conforming: 0.9923240712844806
        p_accept: 0.9824055265685979
        part_form_uncorrected_mm: 0.018337846039855422
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.006708258983469989
      e5:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9978560677722259
        u95_mm: 0.07586212716500725
        tur: 6.5909040345316585
        predicted_cg: 0.8614038506012062
        mean_mm: 3.1969786897339207e-06
        sd_mm: 0.038696522322333185
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03680841412476493, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.004392300301712204, fiducial_pose: 0.01110266578449584}
        shared_sd_mm: 0.004392300301712204
        independent_sd_mm: 0.038446437258898375
        process_sd_mm: 0.2
        false_reject_rate: 0.008463480875888406
        false_accept_rate: 0.00030493592243748294
        p_conforming: 0.987650665695188
        p_accept: 0.9795966390964557
        part_form_uncorrected_mm: 0.01166165142645117
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.004392300301712204
      e6:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9912997608694818
        u95_mm: 0.054888167207906256
        tur: 5.465658907204085
        predicted_cg: 0.714188400941836
        mean_mm: 1.1906098955186824e-06
        sd_mm: 0.028003815202858235
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.027263851073857263, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0034248530440962347, fiducial_pose: 0.005400599241261193}
        shared_sd_mm: 0.0034248530440962347
        independent_sd_mm: 0.02779359724005115
        process_sd_mm: 0.075
        false_reject_rate: 0.0003013625948375689
        false_accept_rate: 3.425585975066918e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9996392733290178
        part_form_uncorrected_mm: 0.018892093171534556
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.0034248530440962347
      e7:
        setting: 4
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9897876118985224
        u95_mm: 0.05490104354160591
        tur: 5.464377007199319
        predicted_cg: 0.7142392610737455
        mean_mm: 1.277266271343974e-06
        sd_mm: 0.028001821084342477
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.02787774179065473, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0013292032656321176, fiducial_pose: 0.0022730409964940813}
        shared_sd_mm: 0.0013292032656321176
        independent_sd_mm: 0.02797025567845528
        process_sd_mm: 0.075
        false_reject_rate: 0.0002967833835780133
        false_accept_rate: 3.416701683144183e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9996438433683716
        part_form_uncorrected_mm: 0.005857257058891972
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.0013292032656321176
    false_reject_rate: 0.039364455501410545
    false_accept_rate: 0.0012692678767529664
    p_conforming: 0.9485551331128859
  candidates: 10262
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        e1:
          neighbours:
          - {g: -0.011905962537639422, cad_mm: 200.0, setting: 3, entity: e2}
          - {g: 0.0615984162024574, cad_mm: 75.0, setting: 1, entity: e6}
          part_form_mm: 0.005197439773611594
          residual_mm: 0.002122111947902388
      '1':
        e6:
          neighbours:
          - {g: -0.11995589363422707, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: 0.011881660039847471, cad_mm: 200.0, setting: 3, entity: e2}
          - {g: -0.003433163597880985, cad_mm: 200.0, setting: 3, entity: e3}
          - {g: -0.0346608307283691, cad_mm: 150.0, setting: 2, entity: e4}
          part_form_mm: 0.018892093171534556
          residual_mm: 0.0034248530440962347
      '2':
        e4:
          neighbours:
          - {g: -0.0546497480261498, cad_mm: 200.0, setting: 3, entity: e3}
          - {g: 0.019172725416183308, cad_mm: 200.0, setting: 2, entity: e5}
          - {g: -0.1788652900526527, cad_mm: 75.0, setting: 1, entity: e6}
          - {g: -0.0627511601933861, cad_mm: 75.0, setting: 4, entity: e7}
          part_form_mm: 0.018337846039855422
          residual_mm: 0.006708258983469989
        e5:
          neighbours:
          - {g: 0.020575134036381414, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: 0.1499446124870924, cad_mm: 75.0, setting: 4, entity: e7}
          part_form_mm: 0.01166165142645117
          residual_mm: 0.004392300301712204
      '3':
        e2:
          neighbours:
          - {g: 0.09957608477898401, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: 0.036660422846233755, cad_mm: 75.0, setting: 1, entity: e6}
          part_form_mm: 0.01518737467409593
          residual_mm: 0.002759661275507912
        e3:
          neighbours:
          - {g: -0.09039502671307277, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: -0.0452768273693713, cad_mm: 75.0, setting: 1, entity: e6}
          part_form_mm: 0.013978003045637896
          residual_mm: 0.004504815925477311
      '4':
        e7:
          neighbours:
          - {g: 0.017201791703058685, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: -0.026291478373963166, cad_mm: 200.0, setting: 2, entity: e5}
          part_form_mm: 0.005857257058891972
          residual_mm: 0.0013292032656321176
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9857327226804582
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.9320324238132276, 0.3623748900804802, 0.0, 69.90243178599206]
    - [0.3548254132038035, 0.912615081650452, -0.20305821551685357, 3.8468263372427884]
    - [-0.07358319852785827, -0.18925684078336177, -0.9791666666666666, 529.8091988895893]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.1808795542938215, -0.30126593187322426, -1.6301266021057534, 0.15615228240248413, -1.5669177226240214,
      -0.01870419477237828]
    focus_distance_mm: 377.2003352891869
    image_distance_mm: 16.708747957819693
    f_number: 8.0
    source: sphere
    entities:
      e1: {image_mean_mm: 1.0302215220019178e-07, image_sd_mm: 0.0012895210649242184, object_per_image: 23.647529107231993,
        mse_mm2: 1.6628645874968542e-06, dL_mm: 0.004228771621193319, image_length_px: 1838.59635704047, binding: focus, margin: -0.08919294485663841,
        sigma_px: 0.200001058208527}
  - index: 1
    cam_T_part:
    - [-0.14578576147309016, -0.003724629219265165, 0.9893091725486479, -85.81151704680332]
    - [0.025540314646390117, -0.9996737929583647, -6.057771557644091e-17, -35.82164425337782]
    - [0.9889864529302081, 0.02526726754945231, 0.14583333333332865, 276.83252696751634]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.5824197621644305, 0.2913682022779902, -0.4943516468711162, 0.3749143880070598, -1.0205621543312762, 1.4802477545417752]
    focus_distance_mm: 441.17647058823525
    image_distance_mm: 16.602102933038186
    f_number: 8.0
    source: fiducial
    entities:
      e6: {image_mean_mm: 4.2635571726952174e-08, image_sd_mm: 0.0010236794152447945, object_per_image: 27.92527101884823,
        mse_mm2: 1.0479195470137162e-06, dL_mm: 0.0026857393774040238, image_length_px: 778.4751818562381, binding: focus,
        margin: -0.14427765234300183, sigma_px: 0.20010397286067122}
  - index: 2
    cam_T_part:
    - [-0.9320324238132562, 0.36237489008040663, 0.0, 289.7551668838032]
    - [0.3548254132037317, 0.9126150816504806, -0.20305821551685088, -164.749162657472]
    - [-0.07358319852784236, -0.18925684078336508, -0.9791666666666672, 714.0975844817642]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.9707957548838912, -0.6581657824393528, -1.1056934862539967, 0.04538423540734815, -1.7127471819698434, 0.7602959186724849]
    focus_distance_mm: 603.8535390319804
    image_distance_mm: 16.43548262109905
    f_number: 8.0
    source: fiducial
    entities:
      e4: {image_mean_mm: 6.334281546466985e-08, image_sd_mm: 0.0010301990446159534, object_per_image: 39.625646467248316,
        mse_mm2: 1.0613100755399354e-06, dL_mm: 0.002523618134095513, image_length_px: 1097.2252756936393, binding: focus,
        margin: -0.3477448864970393, sigma_px: 0.2000021429061984}
      e5: {image_mean_mm: 8.475420189157271e-08, image_sd_mm: 0.0010795906244491441, object_per_image: 37.72059223475271,
        mse_mm2: 1.1655159235817676e-06, dL_mm: 0.0033138398045837797, image_length_px: 1536.8532427055538, binding: focus,
        margin: -0.17621214857979567, sigma_px: 0.2000020792883965}
  - index: 3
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
  - index: 4
    cam_T_part:
    - [-0.6941025777275481, 0.7198761085019929, 0.0, 102.43119339287827]
    - [-0.07498709463562599, -0.07230235184662126, -0.9945598551900007, 115.67287810422226]
    - [-0.7159598782264832, -0.6903265591917164, 0.10416666666666907, 671.4220666072242]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.9281102841833366, 0.8578427022267388, -1.6729492370431593, 1.0011430963080379, -2.5433772673893507, -2.9873005589085277]
    focus_distance_mm: 460.17222820236816
    image_distance_mm: 16.576353008462664
    f_number: 8.0
    source: fiducial
    entities:
      e7: {image_mean_mm: 4.4709816029368785e-08, image_sd_mm: 0.0010221015528128685, object_per_image: 28.567916059081274,
        mse_mm2: 1.0446915862614447e-06, dL_mm: 0.002625322751750343, image_length_px: 760.9631164493742, binding: focus,
        margin: -0.17858880047918604, sigma_px: 0.2000068809691414}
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
  tour_cost: 10.762512624135681
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:15f95fd7f935ea3b0d4a63ca5b174a4de14a95dc0731aa83eedc7effa6eda73f
