recipe_digest: a871eece9298d583c1fb07a94748fd61530f4ad3610c4b03993382a33e60d9b9
entities:
  floor_front: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  floor_left: {nominal_mm: 150.0, tolerance_mm: 0.5, threshold: 0.95}
  floor_back: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  floor_right: {nominal_mm: 150.0, tolerance_mm: 0.5, threshold: 0.95}
  pocket_depth: {nominal_mm: 100.0, tolerance_mm: 0.3, threshold: 0.95}
  rim_back: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  rim_front: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
  top_front: {nominal_mm: 400.0, tolerance_mm: 0.8, threshold: 0.95}
  top_left: {nominal_mm: 300.0, tolerance_mm: 0.8, threshold: 0.95}
  height: {nominal_mm: 200.0, tolerance_mm: 0.5, threshold: 0.95}
settings:
- index: 0
  base_T_tcp:
  - [0.010758963725333638, -0.9998680823534907, 0.012168097234588029, 90.45109915676647]
  - [-0.9996509728126832, -0.010461404611729007, 0.024258845154000903, -491.0631585723718]
  - [-0.024128349595715266, -0.012424850272865627, -0.9996316550817527, 766.6085703801317]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1042
  aperture_step: 32
  entities:
    floor_front: {mean_mm: 3.194551590022248e-06, sd_mm: 0.02490078887886913, p_planned: 1.0}
    floor_left: {mean_mm: 2.460641192946759e-06, sd_mm: 0.022513059038257507, p_planned: 1.0}
    floor_back: {mean_mm: 3.2533401347544784e-06, sd_mm: 0.025078236844774997, p_planned: 1.0}
    floor_right: {mean_mm: 2.3899112645057214e-06, sd_mm: 0.022391018698088756, p_planned: 0.9999999763044525}
- index: 1
  base_T_tcp:
  - [-0.8324845590773595, 0.2423961076258283, -0.49821038317725, 568.1813305369654]
  - [0.5540482460018933, 0.3642119945963448, -0.7485854420801794, 223.54178906870987]
  - [0.0, -0.899218410621135, -0.4375, 537.4744876249999]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1234
  aperture_step: 48
  entities:
    rim_back: {mean_mm: 3.168441002711403e-06, sd_mm: 0.03309826716589686, p_planned: 0.9998440705463977}
    rim_front: {mean_mm: 3.119778641757861e-06, sd_mm: 0.034473830036098, p_planned: 0.9997120865088202}
    top_front: {mean_mm: 6.3930143575459e-06, sd_mm: 0.04165732273438151, p_planned: 1.0}
- index: 2
  base_T_tcp:
  - [-0.013093941600616775, -0.7778021531858903, 0.6283727868015551, -642.0175747157293]
  - [0.016204211524705924, -0.6285091968296032, -0.7776333409965585, 183.63968911163275]
  - [0.9997829625584856, -1.1099820646603816e-16, 0.020833333333333263, 183.02435587500008]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1157
  aperture_step: 49
  entities:
    top_left: {mean_mm: 4.687104132040512e-06, sd_mm: 0.04817632522421366, p_planned: 0.9999669576409747}
    height: {mean_mm: 3.219469613250605e-06, sd_mm: 0.029338526359212247, p_planned: 0.99998203288277}
- index: 3
  base_T_tcp:
  - [-0.8324845590773594, 0.24239610762582828, -0.49821038317725014, 192.1947602952955]
  - [0.5540482460018933, 0.3642119945963447, -0.7485854420801795, -191.14151675683394]
  - [0.0, -0.8992184106211351, -0.43749999999999994, 345.118791]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 630
  aperture_step: 41
  entities:
    pocket_depth: {mean_mm: 1.5974298136838614e-06, sd_mm: 0.01951034574823529, p_planned: 0.9998790114078348}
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
      floor_front:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999732
        probability: 1.0
        u95_mm: 0.050167093034184616
        tur: 9.966692701514367
        predicted_cg: 1.3025723076493783
        mean_mm: 3.194551590022248e-06
        sd_mm: 0.025590389982638784
        budget: {robot_repeatability: 0.003410906714550684, robot_systematic: 0.016372263677048384, localisation: 0.018448956119406393,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0059007436007330475}
        shared_sd_mm: 0.01740315468391837
        independent_sd_mm: 0.01876161684160375
        process_sd_mm: 0.2
        false_reject_rate: 0.006494366528947777
        false_accept_rate: 0.00020391127357296483
        p_conforming: 0.987650665695188
        p_accept: 0.9814404115431771
        part_form_uncorrected_mm: 0.010008266910542522
        corner_correction:
          neighbours: [floor_left, floor_right, pocket_depth]
          residual_mm: 0.0059007436007330475
      floor_left:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.1250000000000029
        probability: 1.0
        u95_mm: 0.044252007749300944
        tur: 11.298922363763225
        predicted_cg: 1.4762647420795425
        mean_mm: 2.460641192946759e-06
        sd_mm: 0.022579509205359928
        budget: {robot_repeatability: 0.0027185537242088165, robot_systematic: 0.012536927438145624, localisation: 0.018500614632643457,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0017310142196453094}
        shared_sd_mm: 0.012655866616630521
        independent_sd_mm: 0.018699285444556187
        process_sd_mm: 0.15
        false_reject_rate: 0.0007097320398703617
        false_accept_rate: 2.1338514199242767e-05
        p_conforming: 0.9991439402629827
        p_accept: 0.998456154310335
        part_form_uncorrected_mm: 0.00472185867236631
        corner_correction:
          neighbours: [floor_front, floor_back, pocket_depth]
          residual_mm: 0.0017310142196453094
      floor_back:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 1.0
        u95_mm: 0.04916277581278294
        tur: 10.170296362110491
        predicted_cg: 1.328912841342739
        mean_mm: 3.2533401347544784e-06
        sd_mm: 0.025083159930679277
        budget: {robot_repeatability: 0.0035192788982128277, robot_systematic: 0.016494099843860105, localisation: 0.01856009986540506,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0004969421209692791}
        shared_sd_mm: 0.016501584200640233
        independent_sd_mm: 0.01889080810810419
        process_sd_mm: 0.2
        false_reject_rate: 0.006217653918246034
        false_accept_rate: 0.00020251597146272733
        p_conforming: 0.987650665695188
        p_accept: 0.9817123116352326
        part_form_uncorrected_mm: 0.003260169015229002
        corner_correction:
          neighbours: [floor_left, floor_right]
          residual_mm: 0.0004969421209692791
      floor_right:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.1250000000000029
        probability: 0.9999999763044525
        u95_mm: 0.043910456340641724
        tur: 11.38680946791301
        predicted_cg: 1.488538980359665
        mean_mm: 2.3899112645057214e-06
        sd_mm: 0.022393322427659398
        budget: {robot_repeatability: 0.0025633854750910286, robot_systematic: 0.01223778555677485, localisation: 0.018574804886607944,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.00032120452369845175}
        shared_sd_mm: 0.012242000150288002
        independent_sd_mm: 0.01875084855865094
        process_sd_mm: 0.15
        false_reject_rate: 0.0006941516313698123
        false_accept_rate: 2.124994143587739e-05
        p_conforming: 0.9991439402629827
        p_accept: 0.9984716328083115
        part_form_uncorrected_mm: 0.0025264105267432755
        corner_correction:
          neighbours: [floor_front, floor_back]
          residual_mm: 0.00032120452369845175
      pocket_depth:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9998790114078348
        u95_mm: 0.041672663230205506
        tur: 7.198963942927258
        predicted_cg: 0.9409367444343907
        mean_mm: 1.5974298136838614e-06
        sd_mm: 0.021255413946048265
        budget: {robot_repeatability: 0.0028982760131000956, robot_systematic: 0.014191712859841313, localisation: 0.013070917064595141,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.008434395732003682}
        shared_sd_mm: 0.016508898971773593
        independent_sd_mm: 0.01338838589067539
        process_sd_mm: 0.1
        false_reject_rate: 0.004021739314666007
        false_accept_rate: 7.60108543876414e-05
        p_conforming: 0.9972824410883627
        p_accept: 0.9933476419415992
        part_form_uncorrected_mm: 0.05595379367996534
        corner_correction:
          neighbours: [floor_front, floor_left, rim_front]
          residual_mm: 0.008434395732003682
      rim_back:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999732
        probability: 0.9998440705463977
        u95_mm: 0.0648666284283073
        tur: 7.7081237627853
        predicted_cg: 1.0071020698807274
        mean_mm: 3.168441002711403e-06
        sd_mm: 0.03309826712726452
        budget: {robot_repeatability: 0.0031631755574913012, robot_systematic: 0.014532933607768818, localisation: 0.029568284494918405,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 6.700506816059715e-12}
        shared_sd_mm: 0.014532933607768818
        independent_sd_mm: 0.029736999303560246
        process_sd_mm: 0.2
        false_reject_rate: 0.007680588918205311
        false_accept_rate: 0.0002720546809778378
        p_conforming: 0.987650665695188
        p_accept: 0.9803369816181693
      rim_front:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999732
        probability: 0.9997120865088202
        u95_mm: 0.06978437716573806
        tur: 7.164927456649772
        predicted_cg: 0.9365313765158452
        mean_mm: 3.119778641757861e-06
        sd_mm: 0.03559232949283827
        budget: {robot_repeatability: 0.002655288133572987, robot_systematic: 0.012732446781362977, localisation: 0.0319261522744329,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.008852624670907142}
        shared_sd_mm: 0.015507551857214414
        independent_sd_mm: 0.032036381726446114
        process_sd_mm: 0.2
        false_reject_rate: 0.008443319404232876
        false_accept_rate: 0.00029006509290557987
        p_conforming: 0.987650665695188
        p_accept: 0.9796016807578258
        part_form_uncorrected_mm: 0.014939185289319866
        corner_correction:
          neighbours: [pocket_depth]
          residual_mm: 0.008852624670907142
      top_front:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.8
        k: 0.25
        requirement_mm: 0.199999999999978
        probability: 1.0
        u95_mm: 0.23951424624343085
        tur: 3.3400935958812163
        predicted_cg: 0.43643812796306947
        mean_mm: 6.3930143575459e-06
        sd_mm: 0.12220136123818748
        budget: {robot_repeatability: 0.005355688679980234, robot_systematic: 0.02494615529150147, localisation: 0.03292929490047445,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.11488185305242514}
        shared_sd_mm: 0.11755913756312909
        independent_sd_mm: 0.033361982313395
        process_sd_mm: 0.4
        false_reject_rate: 0.0927504279453697
        false_accept_rate: 0.0008741216257216057
        p_conforming: 0.9544994481518982
        p_accept: 0.8668433374879121
      top_left:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.8
        k: 0.25
        requirement_mm: 0.20000000000001125
        probability: 0.9999669576409747
        u95_mm: 0.20849868318258308
        tur: 3.8369546885791936
        predicted_cg: 0.5013896928794965
        mean_mm: 4.687104132040512e-06
        sd_mm: 0.10637102056693339
        budget: {robot_repeatability: 0.006478610807383135, robot_systematic: 0.031631050622410076, localisation: 0.03575559460780402,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.09483583557507327}
        shared_sd_mm: 0.09997179138486917
        independent_sd_mm: 0.03633778947254724
        process_sd_mm: 0.3
        false_reject_rate: 0.031579604477564485
        false_accept_rate: 0.00021240595151585253
        p_conforming: 0.9923240712844806
        p_accept: 0.9611992755512662
        part_form_uncorrected_mm: 0.3104575225185313
        corner_correction:
          neighbours: [top_front, height]
          residual_mm: 0.09483583557507327
      height:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.99998203288277
        u95_mm: 0.05768162985319743
        tur: 8.668271012322718
        predicted_cg: 1.1322429771258073
        mean_mm: 3.219469613250605e-06
        sd_mm: 0.029440088396882638
        budget: {robot_repeatability: 0.0028821928773650808, robot_systematic: 0.01232298567345977, localisation: 0.02646858731395688,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0024432925999716046}
        shared_sd_mm: 0.012562868089627095
        independent_sd_mm: 0.02662504742115764
        process_sd_mm: 0.2
        false_reject_rate: 0.00655770595337772
        false_accept_rate: 0.00024490263636129804
        p_conforming: 0.987650665695188
        p_accept: 0.9814188456812625
        part_form_uncorrected_mm: 0.0029822953054557152
        corner_correction:
          neighbours: [top_front, top_left]
          residual_mm: 0.0024432925999716046
    false_reject_rate: 0.15665760268696516
    false_accept_rate: 0.0019354899937273906
    p_conforming: 0.8861766490327287
  candidates: 11631
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        floor_front:
          neighbours:
          - {g: -0.005807515518479387, cad_mm: 150.0, setting: 0, entity: floor_left}
          - {g: -0.003777331365029112, cad_mm: 150.0, setting: 0, entity: floor_right}
          - {g: -0.09954170407725678, cad_mm: 100.0, setting: 3, entity: pocket_depth}
          part_form_mm: 0.010008266910542522
          residual_mm: 0.0059007436007330475
        floor_left:
          neighbours:
          - {g: -0.00560367182255054, cad_mm: 200.0, setting: 0, entity: floor_front}
          - {g: -0.0181458177550553, cad_mm: 200.0, setting: 0, entity: floor_back}
          - {g: -0.02805187288938092, cad_mm: 100.0, setting: 3, entity: pocket_depth}
          part_form_mm: 0.00472185867236631
          residual_mm: 0.0017310142196453094
        floor_back:
          neighbours:
          - {g: -0.01821961168133671, cad_mm: 150.0, setting: 0, entity: floor_left}
          - {g: -0.011850422190207151, cad_mm: 150.0, setting: 0, entity: floor_right}
          part_form_mm: 0.003260169015229002
          residual_mm: 0.0004969421209692791
        floor_right:
          neighbours:
          - {g: -0.0037272669790253837, cad_mm: 200.0, setting: 0, entity: floor_front}
          - {g: -0.012069641030620911, cad_mm: 200.0, setting: 0, entity: floor_back}
          part_form_mm: 0.0025264105267432755
          residual_mm: 0.00032120452369845175
      '1':
        rim_front:
          neighbours:
          - {g: 0.14939185289319865, cad_mm: 100.0, setting: 3, entity: pocket_depth}
          part_form_mm: 0.014939185289319866
          residual_mm: 0.008852624670907142
      '2':
        top_left:
          neighbours:
          - {g: 0.77603718462195, cad_mm: 400.0, setting: 1, entity: top_front}
          - {g: -0.025729060316285513, cad_mm: 200.0, setting: 2, entity: height}
          part_form_mm: 0.3104575225185313
          residual_mm: 0.09483583557507327
        height:
          neighbours:
          - {g: 0.0048553233966686085, cad_mm: 400.0, setting: 1, entity: top_front}
          - {g: -0.007544106487955558, cad_mm: 300.0, setting: 2, entity: top_left}
          part_form_mm: 0.0029822953054557152
          residual_mm: 0.0024432925999716046
      '3':
        pocket_depth:
          neighbours:
          - {g: -0.17468873532162785, cad_mm: 200.0, setting: 0, entity: floor_front}
          - {g: -0.26247835974077677, cad_mm: 150.0, setting: 0, entity: floor_left}
          - {g: 0.0948743705215804, cad_mm: 200.0, setting: 1, entity: rim_front}
          part_form_mm: 0.05595379367996534
          residual_mm: 0.008434395732003682
  format: viper-plan/1
  recipe_name: pocket_block
  complete: true
  worst_probability: 0.9997120865088202
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [0.010758963725333638, -0.9996509728126832, -0.024128349595715266, 125.02399371843529]
    - [-0.9998680823534907, -0.010461404611729007, -0.012424850272865627, 231.08664684676216]
    - [0.012168097234588029, 0.024258845154000903, -0.9996316550817527, 701.001041631177]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.4806539942924062, -1.247559986103423, 0.36388643874169435, -0.6618631184978472, -1.560861258076259, -1.671676483062909]
    focus_distance_mm: 606.6249833710257
    image_distance_mm: 16.43343916564258
    f_number: 8.0
    source: default:floor_front
    entities:
      floor_front: {image_mean_mm: 8.448600042622676e-08, image_sd_mm: 0.0006585487823719474, object_per_image: 37.811608715123555,
        mse_mm2: 4.3368650590145877e-07, dL_mm: 0.0033058630470276956, image_length_px: 1533.153876882442, binding: sensor,
        margin: -0.04319187987546684, sigma_px: 0.10000288977372944}
      floor_left: {image_mean_mm: 6.489634287012815e-08, image_sd_mm: 0.0005937538567549327, object_per_image: 37.9164847219672,
        mse_mm2: 3.5254364662289236e-07, dL_mm: 0.003296719116146946, image_length_px: 1146.6849099641288, binding: sensor,
        margin: -0.04373883212846067, sigma_px: 0.10000552575060591}
      floor_back: {image_mean_mm: 8.552652029537108e-08, image_sd_mm: 0.0006592776173520629, object_per_image: 38.03896292657375,
        mse_mm2: 4.3464698405619874e-07, dL_mm: 0.003286104309449331, image_length_px: 1523.990404382331, binding: focus,
        margin: -0.37558602933524754, sigma_px: 0.1000040405912643}
      floor_right: {image_mean_mm: 6.277858926148267e-08, image_sd_mm: 0.0005881710283014264, object_per_image: 38.06889088493796,
        mse_mm2: 3.459451624743086e-07, dL_mm: 0.0032835209299323037, image_length_px: 1142.0942364981663, binding: focus,
        margin: -0.36807333297642003, sigma_px: 0.10000459227895231}
  - index: 1
    cam_T_part:
    - [-0.8324845590773595, 0.5540482460018933, 0.0, 124.94329336532996]
    - [0.2423961076258283, 0.3642119945963448, -0.899218410621135, 14.126719942221996]
    - [-0.49821038317725, -0.7485854420801794, -0.4375, 1139.4776707914634]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [3.3955870961051953, -0.8983023153910692, 0.4511831285885816, -0.13112981503482235, -2.2135248184912135, 2.7686974240025317]
    focus_distance_mm: 862.8659476117103
    image_distance_mm: 16.302291054117784
    f_number: 16.0
    source: sphere
    entities:
      rim_back: {image_mean_mm: 5.260172398833137e-08, image_sd_mm: 0.0005494897687735607, object_per_image: 60.23454675010761,
        mse_mm2: 3.019390087537625e-07, dL_mm: 0.0020752210607407617, image_length_px: 962.4213615029827, binding: focus,
        margin: -0.1304040866507171, sigma_px: 0.10061121381538339}
      rim_front: {image_mean_mm: 4.773794050921428e-08, image_sd_mm: 0.0005275084665816944, object_per_image: 65.35218336776987,
        mse_mm2: 2.782651845942815e-07, dL_mm: 0.0019127134482494479, image_length_px: 887.055512231647, binding: focus, margin: -0.31274194628231383,
        sigma_px: 0.10012727254524531}
      top_front: {image_mean_mm: 9.482673203722911e-08, image_sd_mm: 0.0006178975299279556, object_per_image: 67.41784958945958,
        mse_mm2: 3.8179736648317795e-07, dL_mm: 0.0029665734107195097, image_length_px: 1719.7527018665717, binding: focus,
        margin: -0.026769149459144045, sigma_px: 0.1001090736618038}
  - index: 2
    cam_T_part:
    - [-0.013093941600616775, 0.016204211524705924, 0.9997829625584856, -202.38722424040304]
    - [-0.7778021531858903, -0.6285091968296032, -1.1099820646603816e-16, 94.27637952444044]
    - [0.6283727868015551, -0.7776333409965585, 0.020833333333333263, 867.3092524828171]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [5.749979437719125, -0.5461195232937412, 0.8108260478389635, -0.2424621485929524, -1.2129220924244772, 1.5630033515457753]
    focus_distance_mm: 736.136895633223
    image_distance_mm: 16.355487965624782
    f_number: 16.649753951500397
    source: sphere
    entities:
      top_left: {image_mean_mm: 6.399228048624047e-08, image_sd_mm: 0.0006577436365174351, object_per_image: 73.24483666507753,
        mse_mm2: 4.3262669547419176e-07, dL_mm: 0.0027305679022064013, image_length_px: 1187.203435741847, binding: focus,
        margin: -0.0049329585934299305, sigma_px: 0.10005364087101183}
      height: {image_mean_mm: 5.938303750432565e-08, image_sd_mm: 0.000541148394114423, object_per_image: 54.21530707343976,
        mse_mm2: 2.9284158797896405e-07, dL_mm: 0.002305621912842309, image_length_px: 1069.2739305935572, binding: focus,
        margin: -0.7753338993451098, sigma_px: 0.10006328304107585}
  - index: 3
    cam_T_part:
    - [-0.8324845590773594, 0.5540482460018933, 0.0, 41.69483745759396]
    - [0.24239610762582828, 0.3642119945963447, -0.8992184106211351, 83.32725123586158]
    - [-0.49821038317725014, -0.7485854420801795, -0.43749999999999994, 557.5757544737385]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.1727388946172677, -1.9754776797147233, 2.5867272430964157, -2.8353887264392896, -2.5580683463678127, 0.8285168567771172]
    focus_distance_mm: 384.61538461538464
    image_distance_mm: 16.69449081803005
    f_number: 11.527459295084029
    source: sphere
    entities:
      pocket_depth: {image_mean_mm: 5.97355338705479e-08, image_sd_mm: 0.0007295850554974426, object_per_image: 26.741701466092707,
        mse_mm2: 5.322943567735405e-07, dL_mm: 0.002804608378980654, image_length_px: 1083.9066198958637, binding: focus,
        margin: -0.002108257502907236, sigma_px: 0.10018043887693112}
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
  tour_cost: 9.495984316978936
  motion:
    model_digest: sha256:3670c8f92b21483b7bc5055e1dcabfe3
    robot_model: ur5e
    clearance_mm: 5.0
    home_joints_rad: [1.138555333226094, -1.315271998843631, 1.3002294200771, -1.5557526364217154, -1.5707939172577108, -0.43224099357014145]
    moves:
    - to: 0
      from: [home, 3]
      strategy: direct
      via: []
      min_clearance_mm: 100.50778106217717
      nearest: [upper_arm, table]
      samples: 102
    - to: 1
      from: [0]
      strategy: direct
      via: []
      min_clearance_mm: 100.50373586231859
      nearest: [upper_arm, table]
      samples: 91
    - to: 2
      from: [1]
      strategy: direct
      via: []
      min_clearance_mm: 100.50012709948794
      nearest: [upper_arm, table]
      samples: 79
    - to: 3
      from: [2]
      strategy: sampled via-point 8
      via:
      - - [-0.7528570680150343, -0.6565079357267192, -0.04694215022395212, 336.8854417826001]
        - [0.0696523787715679, -0.00854804890025533, -0.997534699642805, 79.26431941956258]
        - [0.6544881826826732, -0.7542706816440904, 0.052162798438072915, 409.78878835235156]
        - [0.0, 0.0, 0.0, 1.0]
      min_clearance_mm: 100.50006050478055
      nearest: [upper_arm, table]
      samples: 424
    settings:
    - index: 0
      branches: 4
      free_branches: 4
      clearance_mm: 101.41143712544783
      nearest: [upper_arm, table]
      limit_margin_rad: 4.611508824116677
    - index: 1
      branches: 8
      free_branches: 3
      clearance_mm: 100.93788199154409
      nearest: [upper_arm, table]
      limit_margin_rad: 3.3955870961051957
    - index: 2
      branches: 8
      free_branches: 2
      clearance_mm: 100.50172280918935
      nearest: [upper_arm, table]
      limit_margin_rad: 4.720181955754657
    - index: 3
      branches: 8
      free_branches: 5
      clearance_mm: 101.04528643364989
      nearest: [upper_arm, table]
      limit_margin_rad: 3.7251169608106585
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:3294d416ec12dd93e89c16dd57be8843905377eb6fd12a33a64fcd47f1846058
