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
  - [-0.5612427310765806, -0.06682285262856305, -0.8249492730951901, 344.9902160777687]
  - [-0.03758785460356654, 0.9977648552472578, -0.055248953109717815, -504.6260156991506]
  - [0.8267972847076859, -5.062673241304952e-17, -0.5624999999999981, 292.02242471930083]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 340
  aperture_step: 51
  entities:
    e6: {mean_mm: 1.2668535376925606e-06, sd_mm: 0.026072897589070682, p_planned: 0.9959795181611419}
- index: 2
  base_T_tcp:
  - [-0.24239610762582675, -0.8324845590773601, -0.49821038317724964, 403.21504194849206]
  - [-0.3642119945963433, 0.5540482460018922, -0.7485854420801809, -39.58300514855339]
  - [0.8992184106211358, -5.506124741507722e-17, -0.43749999999999795, 244.3034970142799]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 898
  aperture_step: 41
  entities:
    e4: {mean_mm: 2.43525683499474e-06, sd_mm: 0.04032709544548606, p_planned: 0.9868515276784597}
    e7: {mean_mm: 1.2086895421817743e-06, sd_mm: 0.032882975946243245, p_planned: 0.9774406309129343}
- index: 3
  base_T_tcp:
  - [-0.5612427310765823, -0.06682285262856677, -0.8249492730951886, 634.6284344616273]
  - [-0.03758785460356872, 0.9977648552472577, -0.05524895310972082, -358.8826508171838]
  - [0.8267972847076848, -9.179293821800325e-17, -0.5624999999999999, 391.81159425]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 982
  aperture_step: 49
  entities:
    e2: {mean_mm: 3.3569072307342354e-06, sd_mm: 0.03992088992781477, p_planned: 0.9982695389011292}
    e3: {mean_mm: 3.208458003351888e-06, sd_mm: 0.04157292547621375, p_planned: 0.9973595583314758}
    e5: {mean_mm: 3.206000280471098e-06, sd_mm: 0.03663164820949382, p_planned: 0.9993559460448358}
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
        u95_mm: 0.04814341367283711
        tur: 8.308509295128841
        predicted_cg: 1.085980204054524
        mean_mm: 2.4362193428437195e-06
        sd_mm: 0.02455538928528003
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.023075554995340718, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.003872169910279191, fiducial_pose: 0.007449309014571742}
        shared_sd_mm: 0.003872169910279191
        independent_sd_mm: 0.024248163706507214
        process_sd_mm: 0.15
        false_reject_rate: 0.004472685741647968
        false_accept_rate: 0.00017819925405647102
        p_conforming: 0.9923240712844806
        p_accept: 0.988063916813809
        part_form_uncorrected_mm: 0.005197439773611594
        corner_correction:
          neighbours: [e2, e6]
          residual_mm: 0.003872169910279191
      e2:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9982695389011292
        u95_mm: 0.07117787784737745
        tur: 7.024654501109469
        predicted_cg: 0.9178971698450464
        mean_mm: 3.3569072307342354e-06
        sd_mm: 0.03631488845200433
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.035700482564878615, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.003366224751768298, fiducial_pose: 0.005737176904793724}
        shared_sd_mm: 0.003366224751768298
        independent_sd_mm: 0.03615853501183504
        process_sd_mm: 0.2
        false_reject_rate: 0.0077576281368778935
        false_accept_rate: 0.00028810139268183206
        p_conforming: 0.987650665695188
        p_accept: 0.9802769404942666
        part_form_uncorrected_mm: 0.01518737467409593
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.003366224751768298
      e3:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9973595583314758
        u95_mm: 0.07803656240284021
        tur: 6.407253018385163
        predicted_cg: 0.8374100719743418
        mean_mm: 3.208458003351888e-06
        sd_mm: 0.03980526918519636
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03827719163456631, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.009245788922471573, fiducial_pose: 0.005816480265395204}
        shared_sd_mm: 0.009245788922471573
        independent_sd_mm: 0.03871659646853071
        process_sd_mm: 0.2
        false_reject_rate: 0.009021762225015826
        false_accept_rate: 0.0003154932108875639
        p_conforming: 0.987650665695188
        p_accept: 0.9790558094387949
        part_form_uncorrected_mm: 0.013978003045637896
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.009245788922471573
      e4:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9868515276784597
        u95_mm: 0.08210703527647949
        tur: 4.871689723701237
        predicted_cg: 0.6365883029382373
        mean_mm: 2.43525683499474e-06
        sd_mm: 0.04188997275567897
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03644377663043802, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.020070249608665807, fiducial_pose: 0.004879143677748838}
        shared_sd_mm: 0.020070249608665807
        independent_sd_mm: 0.03676893931183461
        process_sd_mm: 0.15
        false_reject_rate: 0.011204903856104445
        false_accept_rate: 0.0002783937466080066
        p_conforming: 0.9923240712844806
        p_accept: 0.981483569218248
        part_form_uncorrected_mm: 0.09018157463218332
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.020070249608665807
      e5:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9993559460448358
        u95_mm: 0.06570332599696962
        tur: 7.609964829224339
        predicted_cg: 0.9947411058802373
        mean_mm: 3.206000280471098e-06
        sd_mm: 0.033509556543194194
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.0307500690941762, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.010701526760266304, fiducial_pose: 0.00792470538406463}
        shared_sd_mm: 0.010701526760266304
        independent_sd_mm: 0.03175480600981264
        process_sd_mm: 0.2
        false_reject_rate: 0.007388226113205714
        false_accept_rate: 0.0002734665809441431
        p_conforming: 0.987650665695188
        p_accept: 0.9806271458371179
        part_form_uncorrected_mm: 0.01665230328207403
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.010701526760266304
      e6:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9959795181611419
        u95_mm: 0.07851086312284922
        tur: 3.8211272691089575
        predicted_cg: 0.49934518538038314
        mean_mm: 1.2668535376925606e-06
        sd_mm: 0.04005245386468425
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.021022621840845183, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.03263625766523977, fiducial_pose: 0.009855106144915837}
        shared_sd_mm: 0.03263625766523977
        independent_sd_mm: 0.023217961714817666
        process_sd_mm: 0.075
        false_reject_rate: 0.00232733998837013
        false_accept_rate: 3.4995910683896285e-06
        p_conforming: 0.9999371135133258
        p_accept: 0.9976134194742593
        part_form_uncorrected_mm: 0.05792266908906472
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.03263625766523977
      e7:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9774406309129343
        u95_mm: 0.06427124758265962
        tur: 4.66771707852984
        predicted_cg: 0.609925637811633
        mean_mm: 1.2086895421817743e-06
        sd_mm: 0.03279088262588614
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03163565688771398, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.008539287382950695, fiducial_pose: 0.0012279119100553945}
        shared_sd_mm: 0.008539287382950695
        independent_sd_mm: 0.031659478112818294
        process_sd_mm: 0.075
        false_reject_rate: 0.00048685878313645044
        false_accept_rate: 3.8038788612832055e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9994541670843592
        part_form_uncorrected_mm: 0.030118134276900525
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.008539287382950695
    false_reject_rate: 0.04192971150642466
    false_accept_rate: 0.001242710616602305
    p_conforming: 0.9485550592192197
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
          residual_mm: 0.003872169910279191
      '1':
        e6:
          neighbours:
          - {g: -0.1956766198993875, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: -0.012743052302255361, cad_mm: 200.0, setting: 3, entity: e2}
          - {g: 0.02157012832526124, cad_mm: 200.0, setting: 3, entity: e3}
          - {g: -0.33122125678164854, cad_mm: 150.0, setting: 2, entity: e4}
          part_form_mm: 0.05792266908906472
          residual_mm: 0.03263625766523977
      '2':
        e4:
          neighbours:
          - {g: -0.387441718907278, cad_mm: 200.0, setting: 3, entity: e3}
          - {g: 0.222956663002094, cad_mm: 200.0, setting: 3, entity: e5}
          - {g: -0.1366822131251607, cad_mm: 75.0, setting: 1, entity: e6}
          - {g: -0.0786549528299929, cad_mm: 75.0, setting: 2, entity: e7}
          part_form_mm: 0.09018157463218332
          residual_mm: 0.020070249608665807
        e7:
          neighbours:
          - {g: -0.07067534792071227, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: 0.14095339692943296, cad_mm: 200.0, setting: 3, entity: e5}
          part_form_mm: 0.030118134276900525
          residual_mm: 0.008539287382950695
      '3':
        e2:
          neighbours:
          - {g: 0.09957608477898401, cad_mm: 150.0, setting: 0, entity: e1}
          - {g: 0.036660422846233755, cad_mm: 75.0, setting: 1, entity: e6}
          part_form_mm: 0.01518737467409593
          residual_mm: 0.003366224751768298
        e3:
          neighbours:
          - {g: -0.09039502671307277, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: -0.0452768273693713, cad_mm: 75.0, setting: 1, entity: e6}
          part_form_mm: 0.013978003045637896
          residual_mm: 0.009245788922471573
        e5:
          neighbours:
          - {g: 0.10507649199839876, cad_mm: 150.0, setting: 2, entity: e4}
          - {g: 0.07164746813565996, cad_mm: 75.0, setting: 2, entity: e7}
          part_form_mm: 0.01665230328207403
          residual_mm: 0.010701526760266304
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9774406309129343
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
    - [-0.5612427310765806, -0.03758785460356654, 0.8267972847076859, 24.59169772294037]
    - [-0.06682285262856305, 0.9977648552472578, -5.062673241304952e-17, 46.33352564588119]
    - [-0.8249492730951901, -0.055248953109717815, -0.5624999999999981, 495.2973753297442]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.0743287234999137, 0.29459152818291656, -1.4676262298916207, 0.15840817253799777, -2.4176774935248773, 0.6925902421279582]
    focus_distance_mm: 306.8493150684931
    image_distance_mm: 16.88018085908063
    f_number: 18.029492177669567
    source: fiducial
    entities:
      e6: {image_mean_mm: 5.8810982430314823e-08, image_sd_mm: 0.0012103788452224, object_per_image: 21.541104830099655, mse_mm2: 1.4650169524206417e-06,
        dL_mm: 0.003481715566195176, image_length_px: 1009.1929177377314, binding: focus, margin: -0.006018951863118786, sigma_px: 0.20002524501753077}
  - index: 2
    cam_T_part:
    - [-0.24239610762582675, -0.3642119945963433, 0.8992184106211358, 73.61432049642649]
    - [-0.8324845590773601, 0.5540482460018922, -5.506124741507722e-17, 194.34054312301913]
    - [-0.49821038317724964, -0.7485854420801809, -0.43749999999999795, 649.7116555200752]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.92079929560854, 0.509608466428527, -2.124006048131232, 0.6783381086570883, -2.5672005640502036, 0.7200514857344924]
    focus_distance_mm: 501.7605633802816
    image_distance_mm: 16.527008611441328
    f_number: 11.527459295084029
    source: fiducial
    entities:
      e4: {image_mean_mm: 6.522084943820694e-08, image_sd_mm: 0.0010800369729117004, object_per_image: 37.33862493315129,
        mse_mm2: 1.1664798671100284e-06, dL_mm: 0.002678191823588558, image_length_px: 1164.4312276471337, binding: focus,
        margin: -0.006464138304571066, sigma_px: 0.20004650259785586}
      e7: {image_mean_mm: 3.7289309441653944e-08, image_sd_mm: 0.0010144734628948437, object_per_image: 32.41383550084224,
        mse_mm2: 1.0291564083083485e-06, dL_mm: 0.0023138267607377494, image_length_px: 670.6744234022456, binding: focus,
        margin: -0.07446641263437584, sigma_px: 0.20003792455519168}
  - index: 3
    cam_T_part:
    - [-0.5612427310765823, -0.03758785460356872, 0.8267972847076848, 110.12180843025517]
    - [-0.06682285262856677, 0.9977648552472577, -9.179293821800325e-17, -79.72962973615573]
    - [-0.8249492730951886, -0.05524895310972082, -0.5624999999999999, 798.4177892395287]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.5159782270579356, -0.3087899266751175, -0.32062276561032776, -0.09446001113036528, -2.126888854456775,
      1.1342170384137216]
    focus_distance_mm: 556.640625
    image_distance_mm: 16.473512326233347
    f_number: 16.649753951500397
    source: sphere
    entities:
      e2: {image_mean_mm: 9.176396150906949e-08, image_sd_mm: 0.0010912720414804386, object_per_image: 36.58197810479722,
        mse_mm2: 1.1908746769375087e-06, dL_mm: 0.0034169830740674273, image_length_px: 1584.687802466087, binding: sensor,
        margin: -0.174758673485494, sigma_px: 0.20001971685161607}
      e3: {image_mean_mm: 8.181232553416462e-08, image_sd_mm: 0.0010600661467017308, object_per_image: 39.21729375620846,
        mse_mm2: 1.123740242076312e-06, dL_mm: 0.003187369347233672, image_length_px: 1478.2002769779663, binding: focus,
        margin: -0.351446147914794, sigma_px: 0.20004530002247087}
      e5: {image_mean_mm: 1.0179199498186391e-07, image_sd_mm: 0.0011630718105147134, object_per_image: 31.4956031762842,
        mse_mm2: 1.352736046775584e-06, dL_mm: 0.003968807941234185, image_length_px: 1840.6065814419799, binding: focus,
        margin: -0.2045116890289097, sigma_px: 0.20010690414947582}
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
  tour_cost: 5.709625324826676
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:453ed7d8eb621597acc50aa205b0d65110c5b64033627e7309c35b6621a4050c
