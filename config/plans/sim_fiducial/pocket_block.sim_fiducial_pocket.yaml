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
  - [-0.5612427310765898, -0.06682285262857333, -0.8249492730951828, 594.8396358552246]
  - [-0.03758785460357297, 0.9977648552472571, -0.05524895310972587, -390.9296694648021]
  - [0.8267972847076792, -5.062673241304911e-17, -0.5625000000000078, 451.9923106510314]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1067
  aperture_step: 32
  entities:
    floor_left: {mean_mm: 2.365673047660188e-06, sd_mm: 0.023170209419871413, p_planned: 0.9999999314223945}
    pocket_depth: {mean_mm: 1.6876690398004775e-06, sd_mm: 0.0234638711702247, p_planned: 0.9986221229417733}
- index: 1
  base_T_tcp:
  - [-0.9997864907087114, 0.013345064004738741, -0.015776002759537142, 84.82566655799535]
  - [0.020663324910563087, 0.6456954419160467, -0.7633154153379071, 117.33378846843789]
  - [0.0, -0.7634784250753589, -0.6458333333333373, 829.7257715201072]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1250
  aperture_step: 32
  entities:
    floor_front: {mean_mm: 3.170137607636134e-06, sd_mm: 0.02991042667116756, p_planned: 0.9999728104683139}
    top_front: {mean_mm: 6.345320000057495e-06, sd_mm: 0.03528343497321628, p_planned: 0.9999999855847922}
- index: 2
  base_T_tcp:
  - [-0.9462090611864682, -0.10111121493681251, 0.30735148404168194, -237.33356114724162]
  - [-0.32355588779780003, 0.2956903316207713, -0.8988207915137343, 523.7683776780982]
  - [0.0, -0.9499177595981665, -0.3125, 412.48177687500004]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1314
  aperture_step: 32
  entities:
    rim_front: {mean_mm: 3.14486995012847e-06, sd_mm: 0.03472396732563377, p_planned: 0.9996815613149386}
    height: {mean_mm: 3.2718178866632552e-06, sd_mm: 0.035991344404025086, p_planned: 0.9994913439161267}
- index: 3
  base_T_tcp:
  - [-0.5919105234556566, 0.6212945033567265, -0.5134540605752079, 332.9638905834083]
  - [0.8060036800303401, 0.4562643618304065, -0.3770688264773971, -110.00999051768025]
  - [0.0, -0.637036868809185, -0.7708333333333409, 824.5921213557003]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1189
  aperture_step: 32
  entities:
    top_left: {mean_mm: 4.727405504533063e-06, sd_mm: 0.03327039731450065, p_planned: 0.9999999981601513}
- index: 4
  base_T_tcp:
  - [0.44247098154628145, -0.8407338959674668, 0.31206721497272827, -130.12797434779614]
  - [-0.8967828223652984, -0.4148165451996387, 0.15397338516498843, -420.967694155272]
  - [0.0, -0.3479852726768777, -0.9374999999999996, 776.5159381469612]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 970
  aperture_step: 32
  entities:
    rim_back: {mean_mm: 3.19938557036077e-06, sd_mm: 0.026148258304589295, p_planned: 0.999998250820255}
- index: 5
  base_T_tcp:
  - [-0.10799126439629303, -0.7249023854745463, 0.680334049087213, -271.1895550260666]
  - [-0.9941518429365255, 0.07874363028896329, -0.07390232658600898, -451.0526967426046]
  - [0.0, -0.6843361544023723, -0.7291666666666632, 701.1570335863884]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1111
  aperture_step: 32
  entities:
    floor_right: {mean_mm: 2.4086651255804517e-06, sd_mm: 0.02367068469641952, p_planned: 1.0}
- index: 6
  base_T_tcp:
  - [0.0, -1.0, 0.0, 70.0]
  - [-1.0, 0.0, 0.0, -525.0]
  - [0.0, 0.0, -1.0, 763.2206120000001]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1038
  aperture_step: 32
  entities:
    floor_back: {mean_mm: 3.3465643699396455e-06, sd_mm: 0.025257602800274167, p_planned: 1.0}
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
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9999728104683139
        u95_mm: 0.05812953554675918
        tur: 8.601479356355805
        predicted_cg: 1.124204607056855
        mean_mm: 3.170137607636134e-06
        sd_mm: 0.029650593071842438
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.02759879632174354, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.003476864244530532, fiducial_pose: 0.010265258210488962}
        shared_sd_mm: 0.003476864244530532
        independent_sd_mm: 0.029446036822246485
        process_sd_mm: 0.2
        false_reject_rate: 0.005997818220104705
        false_accept_rate: 0.00024054878368293527
        p_conforming: 0.987650665695188
        p_accept: 0.9819674653210657
        part_form_uncorrected_mm: 0.00900307372051624
        corner_correction:
          neighbours: [floor_left, floor_right, pocket_depth]
          residual_mm: 0.003476864244530532
      floor_left:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.1250000000000029
        probability: 0.9999999314223945
        u95_mm: 0.04085600176826029
        tur: 12.23810403269646
        predicted_cg: 1.599515114701907
        mean_mm: 2.365673047660188e-06
        sd_mm: 0.020839648857926225
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.020094218825595336, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.004270795927590786, fiducial_pose: 0.0035033750092774586}
        shared_sd_mm: 0.004270795927590786
        independent_sd_mm: 0.020397334793215996
        process_sd_mm: 0.15
        false_reject_rate: 0.0005320218416502589
        false_accept_rate: 1.9876438277663345e-05
        p_conforming: 0.9991439402629827
        p_accept: 0.9986322503020877
        part_form_uncorrected_mm: 0.018236217968016746
        corner_correction:
          neighbours: [floor_front, floor_back, pocket_depth]
          residual_mm: 0.004270795927590786
      floor_back:
        setting: 6
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 1.0
        u95_mm: 0.08738651936849373
        tur: 5.721706318243288
        predicted_cg: 0.7476277236943786
        mean_mm: 3.3465643699396455e-06
        sd_mm: 0.04458546984937601
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.018395465582107005, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0006975930092467576, fiducial_pose: 0.040607688086131966}
        shared_sd_mm: 0.0006975930092467576
        independent_sd_mm: 0.04458001217679362
        process_sd_mm: 0.2
        false_reject_rate: 0.010191213644459494
        false_accept_rate: 0.00034319583914067564
        p_conforming: 0.987650665695188
        p_accept: 0.9779285025941363
        part_form_uncorrected_mm: 0.004117734888964802
        corner_correction:
          neighbours: [floor_left, floor_right]
          residual_mm: 0.0006975930092467576
      floor_right:
        setting: 5
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.1250000000000029
        probability: 1.0
        u95_mm: 0.042250642757611555
        tur: 11.83413949152108
        predicted_cg: 1.5468711692638004
        mean_mm: 2.4086651255804517e-06
        sd_mm: 0.021548874913220866
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.020631283934165495, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0017813321942753287, fiducial_pose: 0.005960787604597442}
        shared_sd_mm: 0.0017813321942753287
        independent_sd_mm: 0.021475122016865883
        process_sd_mm: 0.15
        false_reject_rate: 0.0005445334257855858
        false_accept_rate: 2.028307736100431e-05
        p_conforming: 0.9991439402629827
        p_accept: 0.9986201560676992
        part_form_uncorrected_mm: 0.0090401776335862
        corner_correction:
          neighbours: [floor_front, floor_back]
          residual_mm: 0.0017813321942753287
      pocket_depth:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9986221229417733
        u95_mm: 0.04779471517034401
        tur: 6.276844603650782
        predicted_cg: 0.8203501302179932
        mean_mm: 1.6876690398004775e-06
        sd_mm: 0.02437983400415303
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.020827930265469485, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.010428346363078584, fiducial_pose: 0.007198834562515117}
        shared_sd_mm: 0.010428346363078584
        independent_sd_mm: 0.022036921250522316
        process_sd_mm: 0.1
        false_reject_rate: 0.003643155377009305
        false_accept_rate: 9.696666554603538e-05
        p_conforming: 0.9972824410883627
        p_accept: 0.9937461528662608
        part_form_uncorrected_mm: 0.06440360969737656
        corner_correction:
          neighbours: [floor_front, floor_left, rim_front]
          residual_mm: 0.010428346363078584
      rim_back:
        setting: 4
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.999998250820255
        u95_mm: 0.046437706836139715
        tur: 10.767112203974715
        predicted_cg: 1.407246015045006
        mean_mm: 3.19938557036077e-06
        sd_mm: 0.02368692678960422
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.0176990237873393, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 4.810218889872431e-12, fiducial_pose: 0.01574214272935129}
        shared_sd_mm: 4.810218889872431e-12
        independent_sd_mm: 0.02368692678960422
        process_sd_mm: 0.2
        false_reject_rate: 0.004523800715852551
        false_accept_rate: 0.00019449607547098764
        p_conforming: 0.987650665695188
        p_accept: 0.9833772269821748
      rim_front:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9996815613149386
        u95_mm: 0.0691493484059238
        tur: 7.230726124342867
        predicted_cg: 0.9452416754527838
        mean_mm: 3.14486995012847e-06
        sd_mm: 0.035264350058799736
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03303894926444577, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.0012124593485544782, fiducial_pose: 0.012269154775250422}
        shared_sd_mm: 0.0012124593485544782
        independent_sd_mm: 0.03524350049864048
        process_sd_mm: 0.2
        false_reject_rate: 0.007431063492282887
        false_accept_rate: 0.000280138768264358
        p_conforming: 0.987650665695188
        p_accept: 0.9805915096584759
        part_form_uncorrected_mm: 0.0017812091057978563
        corner_correction:
          neighbours: [pocket_depth]
          residual_mm: 0.0012124593485544782
      top_front:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.8
        k: 0.25
        requirement_mm: 0.19999999999997797
        probability: 0.9999999855847922
        u95_mm: 0.062231193490176334
        tur: 12.85528936748234
        predicted_cg: 1.6801138542936838
        mean_mm: 6.345320000057495e-06
        sd_mm: 0.031743880450146374
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.027280314890808517, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.009490129439222087, fiducial_pose: 0.01316798423139724}
        shared_sd_mm: 0.009490129439222087
        independent_sd_mm: 0.030292101103422907
        process_sd_mm: 0.4
        false_reject_rate: 0.009053890731768145
        false_accept_rate: 0.0004505742589595842
        p_conforming: 0.9544994481518982
        p_accept: 0.9463080887037574
        part_form_uncorrected_mm: 0.031214509026633672
        corner_correction:
          neighbours: [top_left, height]
          residual_mm: 0.009490129439222087
      top_left:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.8
        k: 0.25
        requirement_mm: 0.20000000000001128
        probability: 0.9999999981601513
        u95_mm: 0.06006407077740747
        tur: 13.319110570522843
        predicted_cg: 1.7407767486372978
        mean_mm: 4.727405504533063e-06
        sd_mm: 0.030637664120389565
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.02608385739509581, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.014999737228909356, fiducial_pose: 0.005771198247312454}
        shared_sd_mm: 0.014999737228909356
        independent_sd_mm: 0.026714684086050444
        process_sd_mm: 0.3
        false_reject_rate: 0.0027863357566341256
        false_accept_rate: 0.0001202821031967277
        p_conforming: 0.9923240712844806
        p_accept: 0.9896794053456888
        part_form_uncorrected_mm: 0.09324741710528993
        corner_correction:
          neighbours: [top_front, height]
          residual_mm: 0.014999737228909356
      height:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9994913439161267
        u95_mm: 0.0791410379145959
        tur: 6.317834756470708
        predicted_cg: 0.8256705658573305
        mean_mm: 3.2718178866632552e-06
        sd_mm: 0.040371226384607585
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03416439447595245, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.008728341033014949, fiducial_pose: 0.019658233203930932}
        shared_sd_mm: 0.008728341033014949
        independent_sd_mm: 0.03941639230838641
        process_sd_mm: 0.2
        false_reject_rate: 0.009155205203546344
        false_accept_rate: 0.0003188876476716508
        p_conforming: 0.987650665695188
        p_accept: 0.978927408829001
        part_form_uncorrected_mm: 0.027141545630978356
        corner_correction:
          neighbours: [top_front, top_left]
          residual_mm: 0.008728341033014949
    false_reject_rate: 0.05262628021566962
    false_accept_rate: 0.001799318830777441
    p_conforming: 0.8861766490327287
  candidates: 12529
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  fiducial_cover:
    cost: sum of (fiducial_pose / tolerance)^2, each entity at its cheapest chosen setting
    among: the covers of the fewest settings whose every entity is at P >= floor
    floor: 0.9719428432673991
    floor_rule: threshold + 0.5 x (best worst P - threshold)
    why: the PnP term is independent per setting (the shared-corner correction leaves it whole), the markers a setting frames
      decide it, and P hardly tells it apart above the threshold
    chosen:
      worst_probability_assessed: 0.9938856865347983
      fiducial_pose_mm: {floor_front: 0.0104519004456188, floor_left: 0.0035945570452112973, floor_back: 0.041714582736947364,
        floor_right: 0.006104806422607254, pocket_depth: 0.00738619764935999, rim_back: 0.01621552437048677, rim_front: 0.01245743762315875,
        top_front: 0.013407401965687177, top_left: 0.005891646071527546, height: 0.01995991598365651}
      fiducial_pose_rms_mm: 0.017277422270373485
    recipe_objective:
      worst_probability_assessed: 0.9938856865347983
      fiducial_pose_mm: {floor_front: 0.0104519004456188, floor_left: 0.0035945570452112973, floor_back: 0.041714582736947364,
        floor_right: 0.009723932799663144, pocket_depth: 0.00738619764935999, rim_back: 0.01621552437048677, rim_front: 0.01245743762315875,
        top_front: 0.013407401965687177, top_left: 0.005891646071527546, height: 0.01995991598365651}
      fiducial_pose_rms_mm: 0.0174424178677236
  fiducials_digest: sha256:08a3431bb752adf3858c9a7a98efeb2d
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        floor_left:
          neighbours:
          - {g: -0.08701089120681633, cad_mm: 200.0, setting: 1, entity: floor_front}
          - {g: -0.012806281503685565, cad_mm: 200.0, setting: 6, entity: floor_back}
          - {g: -0.04812879013103711, cad_mm: 100.0, setting: 0, entity: pocket_depth}
          part_form_mm: 0.018236217968016746
          residual_mm: 0.004270795927590786
        pocket_depth:
          neighbours:
          - {g: -0.26298459911568867, cad_mm: 200.0, setting: 1, entity: floor_front}
          - {g: -0.059767258595082313, cad_mm: 150.0, setting: 0, entity: floor_left}
          - {g: 0.18034800734767484, cad_mm: 200.0, setting: 2, entity: rim_front}
          part_form_mm: 0.06440360969737656
          residual_mm: 0.010428346363078584
      '1':
        floor_front:
          neighbours:
          - {g: -0.04076127823195839, cad_mm: 150.0, setting: 0, entity: floor_left}
          - {g: -0.03082565201140141, cad_mm: 150.0, setting: 5, entity: floor_right}
          - {g: -0.04721443354933899, cad_mm: 100.0, setting: 0, entity: pocket_depth}
          part_form_mm: 0.00900307372051624
          residual_mm: 0.003476864244530532
        top_front:
          neighbours:
          - {g: -0.08974332916332074, cad_mm: 300.0, setting: 3, entity: top_left}
          - {g: 0.07897748288837503, cad_mm: 200.0, setting: 2, entity: height}
          part_form_mm: 0.031214509026633672
          residual_mm: 0.009490129439222087
      '2':
        rim_front:
          neighbours:
          - {g: -0.01781209105797856, cad_mm: 100.0, setting: 0, entity: pocket_depth}
          part_form_mm: 0.0017812091057978563
          residual_mm: 0.0012124593485544782
        height:
          neighbours:
          - {g: -0.007471552983417949, cad_mm: 400.0, setting: 1, entity: top_front}
          - {g: 0.08992167224874946, cad_mm: 300.0, setting: 3, entity: top_left}
          part_form_mm: 0.027141545630978356
          residual_mm: 0.008728341033014949
      '3':
        top_left:
          neighbours:
          - {g: -0.1937453649169611, cad_mm: 400.0, setting: 1, entity: top_front}
          - {g: 0.2592835401890605, cad_mm: 200.0, setting: 2, entity: height}
          part_form_mm: 0.09324741710528993
          residual_mm: 0.014999737228909356
      '5':
        floor_right:
          neighbours:
          - {g: -0.029544638084658195, cad_mm: 200.0, setting: 1, entity: floor_front}
          - {g: -0.03420869263237591, cad_mm: 200.0, setting: 6, entity: floor_back}
          part_form_mm: 0.0090401776335862
          residual_mm: 0.0017813321942753287
      '6':
        floor_back:
          neighbours:
          - {g: -0.019411188416017147, cad_mm: 150.0, setting: 0, entity: floor_left}
          - {g: -0.019411188425522138, cad_mm: 150.0, setting: 5, entity: floor_right}
          part_form_mm: 0.004117734888964802
          residual_mm: 0.0006975930092467576
  format: viper-plan/1
  recipe_name: pocket_block
  complete: true
  worst_probability: 0.9986221229417733
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.5612427310765898, -0.03758785460357297, 0.8267972847076792, 40.96346685100252]
    - [-0.06682285262857333, 0.9977648552472571, -5.062673241304911e-17, -160.16717591684545]
    - [-0.8249492730951828, -0.05524895310972587, -0.5625000000000078, 803.7525223389273]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.452087305293028, -0.6096906539070872, 0.14726673694711856, -0.28960473755839367, -2.1741704409159017, 1.0828411577166897]
    focus_distance_mm: 630.7490144546649
    image_distance_mm: 16.416430110468895
    f_number: 8.0
    source: fiducial
    entities:
      floor_left: {image_mean_mm: 5.745651973518975e-08, image_sd_mm: 0.0005627487687354124, object_per_image: 41.17327430487076,
        mse_mm2: 3.1668618001447434e-07, dL_mm: 0.003035949948367733, image_length_px: 1055.9825907365782, binding: focus,
        margin: -0.40702275303687085, sigma_px: 0.10002801000189104}
      pocket_depth: {image_mean_mm: 3.954015265526122e-08, image_sd_mm: 0.00054973162751374, object_per_image: 42.68241082715992,
        mse_mm2: 3.02204863852329e-07, dL_mm: 0.0017571640998375472, image_length_px: 679.0972366521665, binding: focus, margin: -0.12682032172048252,
        sigma_px: 0.1000145258452334}
  - index: 1
    cam_T_part:
    - [-0.9997864907087114, 0.020663324910563087, 0.0, 199.95729814172952]
    - [0.013345064004738741, 0.6456954419160467, -0.7634784250753589, 167.43170546809145]
    - [-0.015776002759537142, -0.7633154153379071, -0.6458333333333373, 1026.805589762544]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.8313901563671138, -1.3808841595483128, -1.104253343378752, 0.06548534471614875, -1.7843302918759045, 0.18447118816339403]
    focus_distance_mm: 896.0
    image_distance_mm: 16.29090909090909
    f_number: 8.0
    source: fiducial
    entities:
      floor_front: {image_mean_mm: 5.623805231442555e-08, image_sd_mm: 0.0005306091873829412, object_per_image: 56.369975082208995,
        mse_mm2: 2.815461128979038e-07, dL_mm: 0.0022174925537522326, image_length_px: 1028.402343769173, binding: contrast,
        margin: -0.3979901490790269, sigma_px: 0.10034788089170239}
      top_front: {image_mean_mm: 1.1348911845901525e-07, image_sd_mm: 0.0006310613068024972, object_per_image: 55.91126344283839,
        mse_mm2: 3.982383858230555e-07, dL_mm: 0.0035770967723605562, image_length_px: 2073.6792883251887, binding: focus,
        margin: -0.809882664737521, sigma_px: 0.10000367955942163}
  - index: 2
    cam_T_part:
    - [-0.9462090611864682, -0.32355588779780003, 0.0, 262.0418869917986]
    - [-0.10111121493681251, 0.2956903316207713, -0.9499177595981665, 48.68369433250558]
    - [0.30735148404168194, -0.8988207915137343, -0.3125, 1111.956067282254]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.1832151577522785, -2.388251142834628, -1.021578500654293, 0.5983018390353512, -1.839199641442057, 0.09060540506786374]
    focus_distance_mm: 1058.601134215501
    image_distance_mm: 16.245539729047604
    f_number: 8.0
    source: sphere
    entities:
      rim_front: {image_mean_mm: 4.6445935898308094e-08, image_sd_mm: 0.0005128311142009059, object_per_image: 67.71033653006936,
        mse_mm2: 2.6299575384976755e-07, dL_mm: 0.001846099228062267, image_length_px: 856.1619608404899, binding: focus,
        margin: -0.7991222657290951, sigma_px: 0.10000855719022869}
      height: {image_mean_mm: 4.6845677000221374e-08, image_sd_mm: 0.0005153217425784603, object_per_image: 69.84247205239011,
        mse_mm2: 2.655565005686184e-07, dL_mm: 0.0017897419195905978, image_length_px: 830.0252380710195, binding: contrast,
        margin: -0.860427653088156, sigma_px: 0.10025822977850034}
  - index: 3
    cam_T_part:
    - [-0.5919105234556566, 0.8060036800303401, 0.0, -120.90055200455832]
    - [0.6212945033567265, 0.4562643618304065, -0.637036868809185, 14.09368358131679]
    - [-0.5134540605752079, -0.3770688264773971, -0.7708333333333409, 998.0937409259193]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.16156917628123413, -2.067806291214002, -0.1780332734791461, 0.04048549367567711, -1.277029193111125, -0.37476958460318555]
    focus_distance_mm: 782.6310821247748
    image_distance_mm: 16.333928542644628
    f_number: 8.0
    source: fiducial
    entities:
      top_left: {image_mean_mm: 8.84317739377748e-08, image_sd_mm: 0.0006223625731523692, object_per_image: 53.45822314793223,
        mse_mm2: 3.8733518028101674e-07, dL_mm: 0.0037412391999367698, image_length_px: 1626.6257391028516, binding: focus,
        margin: -0.07425201762568236, sigma_px: 0.10000534323532306}
  - index: 4
    cam_T_part:
    - [0.44247098154628145, -0.8967828223652984, 0.0, 160.60972146528462]
    - [-0.8407338959674668, -0.4148165451996387, -0.3479852726768777, 344.3740806916403]
    - [0.31206721497272827, 0.15397338516498843, -0.9374999999999996, 640.457418426274]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-1.6340681276597144, -2.1871593007677914, 0.35351465377984725, -3.061634502756458, 1.8772790087273137, -2.120745222157102]
    focus_distance_mm: 548.0769230769231
    image_distance_mm: 16.48113343935232
    f_number: 8.0
    source: fiducial
    entities:
      rim_back: {image_mean_mm: 8.820056235798305e-08, image_sd_mm: 0.0007208543754501316, object_per_image: 36.27398153512105,
        mse_mm2: 5.196310383849386e-07, dL_mm: 0.003445996130283364, image_length_px: 1598.1431328850726, binding: focus,
        margin: -0.003164806300037526, sigma_px: 0.10000460353753701}
  - index: 5
    cam_T_part:
    - [-0.10799126439629303, -0.9941518429365255, 0.0, 132.82899746695023]
    - [-0.7249023854745463, 0.07874363028896329, -0.6843361544023723, 365.7498113739601]
    - [0.680334049087213, -0.07390232658600898, -0.7291666666666632, 558.3239508992115]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.6773687942058242, -1.1015650317852952, 0.2793774287895947, -0.16278927719014202, -1.0655964052145648, -2.5113941100777875]
    focus_distance_mm: 678.2181899308396
    image_distance_mm: 16.386579535102676
    f_number: 8.0
    source: fiducial
    entities:
      floor_right: {image_mean_mm: 5.700247276248703e-08, image_sd_mm: 0.0005601806350527512, object_per_image: 42.25544978753236,
        mse_mm2: 3.138023471373855e-07, dL_mm: 0.0029581983064557184, image_length_px: 1028.9385413758782, binding: focus,
        margin: -0.42209766758354933, sigma_px: 0.10007127524318199}
  - index: 6
    cam_T_part:
    - [0.0, -1.0, 0.0, 75.0]
    - [-1.0, 0.0, 0.0, 200.0]
    - [0.0, 0.0, -1.0, 703.2206120000001]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.4489347172646028, -0.9403937873487584, -0.20355332183899355, -0.42684921760714456, -1.5707963267948957,
      -1.6926579363251908]
    focus_distance_mm: 602.9353431178104
    image_distance_mm: 16.436163885855166
    f_number: 8.0
    source: sphere
    entities:
      floor_back: {image_mean_mm: 8.876525246957961e-08, image_sd_mm: 0.0006699400464193465, object_per_image: 37.701288250000005,
        mse_mm2: 4.4881967367562624e-07, dL_mm: 0.003315536571883517, image_length_px: 1537.640149279345, binding: focus,
        margin: -0.38189729389884064, sigma_px: 0.10000472063169132}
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
  tour_cost: 13.971951928658026
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:26a28290edbe687e846238ce2bd53675e5fb5c68e0acb3b6e979f6462d19a101
