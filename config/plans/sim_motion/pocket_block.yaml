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
  - [0.0, -1.0, 0.0, 70.0]
  - [-1.0, 0.0, 0.0, -525.0]
  - [0.0, 0.0, -1.0, 763.2206120000001]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1038
  aperture_step: 32
  entities:
    floor_back: {mean_mm: 3.3465643699396455e-06, sd_mm: 0.025257602800274167, p_planned: 1.0}
- index: 1
  base_T_tcp:
  - [-0.4050400184334567, 0.2095268443997425, -0.889966901038073, 595.1725469624682]
  - [0.9142989573806946, 0.09282167089100049, -0.3942607689658936, -128.744135692135]
  - [0.0, -0.9733871988519723, -0.22916666666666666, 386.73208537500005]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1167
  aperture_step: 32
  entities:
    top_left: {mean_mm: 4.73203492582252e-06, sd_mm: 0.03314868195901092, p_planned: 0.9999999983947684}
- index: 2
  base_T_tcp:
  - [-0.8324845590773595, 0.2423961076258283, -0.49821038317725, 568.1813305369654]
  - [0.5540482460018933, 0.3642119945963448, -0.7485854420801794, 223.54178906870987]
  - [0.0, -0.899218410621135, -0.4375, 537.4744876249999]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1187
  aperture_step: 32
  entities:
    rim_back: {mean_mm: 3.168441002711403e-06, sd_mm: 0.032969217088539435, p_planned: 0.9998532022031361}
- index: 3
  base_T_tcp:
  - [-0.999786490708712, 0.013345064004726976, -0.015776002759523393, 81.79648276227756]
  - [0.020663324910544994, 0.6456954419160432, -0.7633154153379107, 195.76797440205428]
  - [0.0, -0.7634784250753623, -0.6458333333333334, 682.9209211041666]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1218
  aperture_step: 32
  entities:
    floor_front: {mean_mm: 3.10220813111287e-06, sd_mm: 0.028888619141298155, p_planned: 0.9999848820967263}
    rim_front: {mean_mm: 3.1546474419983235e-06, sd_mm: 0.027574842241845074, p_planned: 0.9999941880529474}
    top_front: {mean_mm: 6.537265893554138e-06, sd_mm: 0.03570245602710228, p_planned: 1.0}
- index: 4
  base_T_tcp:
  - [-0.5000000000000006, 5.551115123125789e-17, -0.8660254037844385, 490.6072752367236]
  - [1.1102230246251565e-16, 1.0, 0.0, -450.0]
  - [0.8660254037844385, -9.614813431917818e-17, -0.5000000000000006, 400.5727505000003]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 919
  aperture_step: 32
  entities:
    floor_left: {mean_mm: 2.3675135859828325e-06, sd_mm: 0.021553301508473365, p_planned: 0.9999999933516998}
    pocket_depth: {mean_mm: 1.6318279228809791e-06, sd_mm: 0.020902941178478508, p_planned: 0.9996701255970554}
- index: 5
  base_T_tcp:
  - [0.7249023854745492, -0.10799126439630186, 0.6803340490872084, -438.9797527858885]
  - [-0.07874363028897016, -0.9941518429365245, -0.07390232658601455, -405.5739488593846]
  - [0.6843361544023683, -7.597657552009454e-17, -0.7291666666666667, 538.3352611458333]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1110
  aperture_step: 32
  entities:
    floor_right: {mean_mm: 2.4456521326335986e-06, sd_mm: 0.02372181739451801, p_planned: 1.0}
- index: 6
  base_T_tcp:
  - [-9.61481343191782e-17, -0.8660254037844387, 0.49999999999999983, -356.0630789999999]
  - [-5.5511151231257815e-17, -0.4999999999999999, -0.8660254037844386, 39.75781930034463]
  - [0.9999999999999999, -1.1102230246251564e-16, 0.0, 149.99999999999994]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1042
  aperture_step: 32
  entities:
    height: {mean_mm: 3.325761438122058e-06, sd_mm: 0.025332505260280004, p_planned: 1.0}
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
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9999848820967263
        u95_mm: 0.0569990341877547
        tur: 8.772078459312153
        predicted_cg: 1.1463082548322239
        mean_mm: 3.10220813111287e-06
        sd_mm: 0.029078856575286614
        budget: {robot_repeatability: 0.0023135299067209743, robot_systematic: 0.011314950338424352, localisation: 0.026479648637973828,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0033207809240054756}
        shared_sd_mm: 0.011792187545415313
        independent_sd_mm: 0.026580523181830743
        process_sd_mm: 0.2
        false_reject_rate: 0.006388864583510557
        false_accept_rate: 0.0002420492742603964
        p_conforming: 0.987650665695188
        p_accept: 0.9815827486105078
        part_form_uncorrected_mm: 0.010386049804876722
        corner_correction:
          neighbours: [floor_left, floor_right, pocket_depth]
          residual_mm: 0.0033207809240054756
      floor_left:
        setting: 4
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.1250000000000029
        probability: 0.9999999933516998
        u95_mm: 0.04277051642602241
        tur: 11.690296067965882
        predicted_cg: 1.5275204480239728
        mean_mm: 2.3675135859828325e-06
        sd_mm: 0.021821857361355734
        budget: {robot_repeatability: 0.0027718977699134804, robot_systematic: 0.013579470426952291, localisation: 0.016506343337083496,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.003413012454467686}
        shared_sd_mm: 0.014001809564867799
        independent_sd_mm: 0.01673746658274579
        process_sd_mm: 0.15
        false_reject_rate: 0.0007217354807533027
        false_accept_rate: 2.019594715593475e-05
        p_conforming: 0.9991439402629827
        p_accept: 0.998443018578071
        part_form_uncorrected_mm: 0.01732436097719623
        corner_correction:
          neighbours: [floor_front, floor_back, pocket_depth]
          residual_mm: 0.003413012454467686
      floor_back:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 1.0
        u95_mm: 0.04951283850237176
        tur: 10.098390945129292
        predicted_cg: 1.3191383112270416
        mean_mm: 3.3465643699396455e-06
        sd_mm: 0.025269020730909704
        budget: {robot_repeatability: 0.0037031738649979523, robot_systematic: 0.01690679879856668, localisation: 0.018395465582107005,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0007595475146700611}
        shared_sd_mm: 0.01692385174959463
        independent_sd_mm: 0.018764505073592726
        process_sd_mm: 0.2
        false_reject_rate: 0.006336624270776116
        false_accept_rate: 0.0002026860135199993
        p_conforming: 0.987650665695188
        p_accept: 0.9815949805294157
        part_form_uncorrected_mm: 0.004117734888964802
        corner_correction:
          neighbours: [floor_left, floor_right]
          residual_mm: 0.0007595475146700611
      floor_right:
        setting: 5
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.1250000000000029
        probability: 1.0
        u95_mm: 0.04668846326129433
        tur: 10.70928373036664
        predicted_cg: 1.3993751318878325
        mean_mm: 2.4456521326335986e-06
        sd_mm: 0.023820155563551333
        budget: {robot_repeatability: 0.0024776686770344933, robot_systematic: 0.01133050313288045, localisation: 0.020693126290282478,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.002162219250870301}
        shared_sd_mm: 0.011534968284873947
        independent_sd_mm: 0.020840928907770347
        process_sd_mm: 0.15
        false_reject_rate: 0.0007269803920647852
        false_accept_rate: 2.2563086804109074e-05
        p_conforming: 0.9991439402629827
        p_accept: 0.9984401452963652
        part_form_uncorrected_mm: 0.014272506824101156
        corner_correction:
          neighbours: [floor_front, floor_back]
          residual_mm: 0.002162219250870301
      pocket_depth:
        setting: 4
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000284
        probability: 0.9996701255970554
        u95_mm: 0.04545177422176433
        tur: 6.600402407533448
        predicted_cg: 0.8626346255318819
        mean_mm: 1.6318279228809791e-06
        sd_mm: 0.023184786939972914
        budget: {robot_repeatability: 0.002459232977365771, robot_systematic: 0.011560348957528046, localisation: 0.017240749819464045,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.010030024738643766}
        shared_sd_mm: 0.015305001283163151
        independent_sd_mm: 0.017415260008805864
        process_sd_mm: 0.1
        false_reject_rate: 0.004066801189791833
        false_accept_rate: 8.864999031261888e-05
        p_conforming: 0.9972824410883627
        p_accept: 0.9933153416606988
        part_form_uncorrected_mm: 0.06688787438557652
        corner_correction:
          neighbours: [floor_front, floor_left, rim_front]
          residual_mm: 0.010030024738643766
      rim_back:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999732
        probability: 0.9998532022031361
        u95_mm: 0.06459783524495728
        tur: 7.740197455595567
        predicted_cg: 1.0110441289226844
        mean_mm: 3.168441002711403e-06
        sd_mm: 0.03296921704975587
        budget: {robot_repeatability: 0.0031631755574913012, robot_systematic: 0.014532933607768818, localisation: 0.029423756286690972,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 6.700506816059715e-12}
        shared_sd_mm: 0.014532933607768818
        independent_sd_mm: 0.029593295078887326
        process_sd_mm: 0.2
        false_reject_rate: 0.007648275614412401
        false_accept_rate: 0.00027110983179804175
        p_conforming: 0.987650665695188
        p_accept: 0.9803679510249913
      rim_front:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9999941880529474
        u95_mm: 0.05430487442648655
        tur: 9.207276607864339
        predicted_cg: 1.2033188158414563
        mean_mm: 3.1546474419983235e-06
        sd_mm: 0.027701165222804247
        budget: {robot_repeatability: 0.0026192284200324315, robot_systematic: 0.01242643612314519, localisation: 0.024476422331455378,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.0026424670886159908}
        shared_sd_mm: 0.01270428852935206
        independent_sd_mm: 0.02461616557598021
        process_sd_mm: 0.2
        false_reject_rate: 0.00617228621156829
        false_accept_rate: 0.00023166519135420121
        p_conforming: 0.987650665695188
        p_accept: 0.9817862683008256
        part_form_uncorrected_mm: 0.003770753360657837
        corner_correction:
          neighbours: [pocket_depth]
          residual_mm: 0.0026424670886159908
      top_front:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.8
        k: 0.25
        requirement_mm: 0.19999999999997797
        probability: 1.0
        u95_mm: 0.07493406744218375
        tur: 10.676051992203003
        predicted_cg: 1.3950531584099022
        mean_mm: 6.537265893554138e-06
        sd_mm: 0.0382303233477664
        budget: {robot_repeatability: 0.005168576499719458, robot_systematic: 0.023682418208403826, localisation: 0.026212482539938933,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.01367085466007814}
        shared_sd_mm: 0.02734500318768892
        independent_sd_mm: 0.02671719341435503
        process_sd_mm: 0.4
        false_reject_rate: 0.014060391366535035
        false_accept_rate: 0.0005009409443048129
        p_conforming: 0.9544994481518982
        p_accept: 0.9415797532960455
        part_form_uncorrected_mm: 0.03356613823892545
        corner_correction:
          neighbours: [top_left, height]
          residual_mm: 0.01367085466007814
      top_left:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.8
        k: 0.25
        requirement_mm: 0.20000000000001125
        probability: 0.9999999983947684
        u95_mm: 0.0717280520964207
        tur: 11.153237493813396
        predicted_cg: 1.457818165415816
        mean_mm: 4.73203492582252e-06
        sd_mm: 0.03658435228656997
        budget: {robot_repeatability: 0.0043860966445543395, robot_systematic: 0.02143472694722039, localisation: 0.02490280601835522,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.015478363013017943}
        shared_sd_mm: 0.026439123299849748
        independent_sd_mm: 0.025286114596022848
        process_sd_mm: 0.3
        false_reject_rate: 0.004132124810775262
        false_accept_rate: 0.00012944689277794111
        p_conforming: 0.9923240712844806
        p_accept: 0.9883531112619744
        part_form_uncorrected_mm: 0.12600413644100567
        corner_correction:
          neighbours: [top_front, height]
          residual_mm: 0.015478363013017943
      height:
        setting: 6
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 1.0
        u95_mm: 0.05061392471734007
        tur: 9.878704384066518
        predicted_cg: 1.2906772185869726
        mean_mm: 3.325761438122058e-06
        sd_mm: 0.025826235137106173
        budget: {robot_repeatability: 0.003726415873719194, robot_systematic: 0.016882581203043822, localisation: 0.01851561763611724,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.00502579362577959}
        shared_sd_mm: 0.01761477078040743
        independent_sd_mm: 0.018886880941828433
        process_sd_mm: 0.2
        false_reject_rate: 0.006581509423411198
        false_accept_rate: 0.00020540686037620988
        p_conforming: 0.987650665695188
        p_accept: 0.9813558403922529
        part_form_uncorrected_mm: 0.012566377586217946
        corner_correction:
          neighbours: [top_front, top_left]
          residual_mm: 0.00502579362577959
    false_reject_rate: 0.055466091360784286
    false_accept_rate: 0.0016507712045441547
    p_conforming: 0.8861766490327287
  candidates: 11631
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  corner_correction:
    g_min: 0.001
    settings:
      '0':
        floor_back:
          neighbours:
          - {g: -0.019411188416017147, cad_mm: 150.0, setting: 4, entity: floor_left}
          - {g: -0.019411188425522138, cad_mm: 150.0, setting: 5, entity: floor_right}
          part_form_mm: 0.004117734888964802
          residual_mm: 0.0007595475146700611
      '1':
        top_left:
          neighbours:
          - {g: -0.3124314603362352, cad_mm: 400.0, setting: 3, entity: top_front}
          - {g: 0.08045116764074525, cad_mm: 200.0, setting: 6, entity: height}
          part_form_mm: 0.12600413644100567
          residual_mm: 0.015478363013017943
      '3':
        floor_front:
          neighbours:
          - {g: -0.049767027011270656, cad_mm: 150.0, setting: 4, entity: floor_left}
          - {g: -0.04002469471231506, cad_mm: 150.0, setting: 5, entity: floor_right}
          - {g: -0.04012297889165521, cad_mm: 100.0, setting: 4, entity: pocket_depth}
          part_form_mm: 0.010386049804876722
          residual_mm: 0.0033207809240054756
        rim_front:
          neighbours:
          - {g: 0.037707533606578365, cad_mm: 100.0, setting: 4, entity: pocket_depth}
          part_form_mm: 0.003770753360657837
          residual_mm: 0.0026424670886159908
        top_front:
          neighbours:
          - {g: -0.10406891062270318, cad_mm: 300.0, setting: 1, entity: top_left}
          - {g: 0.06163505537374753, cad_mm: 200.0, setting: 6, entity: height}
          part_form_mm: 0.03356613823892545
          residual_mm: 0.01367085466007814
      '4':
        floor_left:
          neighbours:
          - {g: -0.060013346838401094, cad_mm: 200.0, setting: 3, entity: floor_front}
          - {g: -0.060013346846687896, cad_mm: 200.0, setting: 0, entity: floor_back}
          - {g: -0.03464872195148884, cad_mm: 100.0, setting: 4, entity: pocket_depth}
          part_form_mm: 0.01732436097719623
          residual_mm: 0.003413012454467686
        pocket_depth:
          neighbours:
          - {g: -0.281466388962075, cad_mm: 200.0, setting: 3, entity: floor_front}
          - {g: -0.04504464004459527, cad_mm: 150.0, setting: 4, entity: floor_left}
          - {g: 0.1774402486951487, cad_mm: 200.0, setting: 3, entity: rim_front}
          part_form_mm: 0.06688787438557652
          residual_mm: 0.010030024738643766
      '5':
        floor_right:
          neighbours:
          - {g: -0.06826892752573861, cad_mm: 200.0, setting: 3, entity: floor_front}
          - {g: -0.02078376314784691, cad_mm: 200.0, setting: 0, entity: floor_back}
          part_form_mm: 0.014272506824101156
          residual_mm: 0.002162219250870301
      '6':
        height:
          neighbours:
          - {g: 0.01276634471736315, cad_mm: 400.0, setting: 3, entity: top_front}
          - {g: -0.038273448360826016, cad_mm: 300.0, setting: 1, entity: top_left}
          part_form_mm: 0.012566377586217946
          residual_mm: 0.00502579362577959
  format: viper-plan/1
  recipe_name: pocket_block
  complete: true
  worst_probability: 0.9996701255970554
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [0.0, -1.0, 0.0, 75.0]
    - [-1.0, 0.0, 0.0, 200.0]
    - [0.0, 0.0, -1.0, 703.2206120000001]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-1.1838316526712547, -2.0058438559815337, -0.20355332212901034, -2.502991802274146, 1.5707963267948968, -1.1838316526712547]
    focus_distance_mm: 602.9353431178104
    image_distance_mm: 16.436163885855166
    f_number: 8.0
    source: sphere
    entities:
      floor_back: {image_mean_mm: 8.876525246957961e-08, image_sd_mm: 0.0006699400464193465, object_per_image: 37.701288250000005,
        mse_mm2: 4.4881967367562624e-07, dL_mm: 0.003315536571883517, image_length_px: 1537.640149279345, binding: focus,
        margin: -0.38189729389884064, sigma_px: 0.10000472063169132}
  - index: 1
    cam_T_part:
    - [-0.4050400184334567, 0.9142989573806946, 0.0, -137.14484360710418]
    - [0.2095268443997425, 0.09282167089100049, -0.9733871988519723, 180.7541891367444]
    - [-0.889966901038073, -0.3942607689658936, -0.22916666666666666, 859.8033666782175]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.06440380882631867, -2.22984184792744, -0.8919502795914162, -2.91559803877147, 1.2279535928905467, 3.0574586112285487]
    focus_distance_mm: 750.0616827041697
    image_distance_mm: 16.348744534733015
    f_number: 8.0
    source: sphere
    entities:
      top_left: {image_mean_mm: 9.274855600810557e-08, image_sd_mm: 0.0006497188700981103, object_per_image: 51.02003879617246,
        mse_mm2: 4.2213461876385977e-07, dL_mm: 0.003920028379418154, image_length_px: 1704.3601649643185, binding: focus,
        margin: -0.005213876287889434, sigma_px: 0.10003993668937584}
  - index: 2
    cam_T_part:
    - [-0.8324845590773595, 0.5540482460018933, 0.0, 124.94329336532996]
    - [0.2423961076258283, 0.3642119945963448, -0.899218410621135, 14.126719942221996]
    - [-0.49821038317725, -0.7485854420801794, -0.4375, 1139.4776707914634]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.6451339126329532, -2.306609324252189, -0.3230900312731055, -3.177283771878708, 1.267615396985454, 2.9887989434371454]
    focus_distance_mm: 779.5538080177793
    image_distance_mm: 16.33527434126036
    f_number: 8.0
    source: sphere
    entities:
      rim_back: {image_mean_mm: 5.260172398833137e-08, image_sd_mm: 0.0005473473092661818, object_per_image: 60.23454675010761,
        mse_mm2: 2.995890797278706e-07, dL_mm: 0.0020752210607407617, image_length_px: 962.4213615029827, binding: focus,
        margin: -0.1304040866507171, sigma_px: 0.10011943153214599}
  - index: 3
    cam_T_part:
    - [-0.999786490708712, 0.020663324910544994, 0.0, 195.30805003686976]
    - [0.013345064004726976, 0.6456954419160432, -0.7634784250753623, 4.745197783017318]
    - [-0.015776002759523393, -0.7633154153379107, -0.6458333333333334, 991.8163586696012]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [1.761201468830652, -1.295826593076057, -1.1509224709093462, -3.1232362452483073, 1.7314398458272988, 3.2790964936669775]
    focus_distance_mm: 832.0950965824666
    image_distance_mm: 16.313688932909955
    f_number: 8.0
    source: sphere
    entities:
      floor_front: {image_mean_mm: 5.725681037153e-08, image_sd_mm: 0.0005331912361003604, object_per_image: 54.18059635147598,
        mse_mm2: 2.8429289753257264e-07, dL_mm: 0.0023070990062403055, image_length_px: 1069.9589594158165, binding: focus,
        margin: -0.7765322023487784, sigma_px: 0.1001692320601165}
      rim_front: {image_mean_mm: 6.291108694222035e-08, image_sd_mm: 0.0005499071860137351, object_per_image: 50.144538829787784,
        mse_mm2: 3.023979171873495e-07, dL_mm: 0.0024927938897653704, image_length_px: 1156.0783256883124, binding: focus,
        margin: -0.6616546884224215, sigma_px: 0.1000438056198042}
      top_front: {image_mean_mm: 1.2168806495585968e-07, image_sd_mm: 0.0006645840721261718, object_per_image: 53.72150420770864,
        mse_mm2: 4.4167200373178974e-07, dL_mm: 0.003722903946000817, image_length_px: 2158.2051860876677, binding: focus,
        margin: -0.7445683483274479, sigma_px: 0.10000596314286361}
  - index: 4
    cam_T_part:
    - [-0.5000000000000006, 1.1102230246251565e-16, 0.8660254037844385, -36.60254037844375]
    - [5.551115123125789e-17, 1.0, -9.614813431917818e-17, -150.0]
    - [-0.8660254037844385, 0.0, -0.5000000000000006, 677.7480413784439]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-0.4792552500366449, -2.2768551153915086, -0.7419214176582367, -2.6875740412099893, 1.1599991607087328, 1.3165853526150304]
    focus_distance_mm: 514.4404332129964
    image_distance_mm: 16.513601993220732
    f_number: 8.0
    source: sphere
    entities:
      floor_left: {image_mean_mm: 7.000005969877835e-08, image_sd_mm: 0.0006372645129605796, object_per_image: 33.8215938125,
        mse_mm2: 4.0610606437889313e-07, dL_mm: 0.0036958636749343434, image_length_px: 1285.5177999771333, binding: focus,
        margin: -0.3063816975206191, sigma_px: 0.10002825946008843}
      pocket_depth: {image_mean_mm: 4.6184977130358664e-08, image_sd_mm: 0.000591607636288545, object_per_image: 35.332439773112576,
        mse_mm2: 3.4999959744797154e-07, dL_mm: 0.002122695191207165, image_length_px: 820.3652912877621, binding: focus,
        margin: -0.025087812632183387, sigma_px: 0.1000111519502787}
  - index: 5
    cam_T_part:
    - [0.7249023854745492, -0.07874363028897016, 0.6843361544023683, -129.11230944434615]
    - [-0.10799126439630186, -0.9941518429365245, -7.597657552009454e-17, 159.9219028801089]
    - [0.6803340490872084, -0.07390232658601455, -0.7291666666666667, 557.1141117458479]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-2.2672148843407953, -1.965614777334785, -0.9123350717478712, -2.314558876100904, 2.176475994241585, -3.882475129325555]
    focus_distance_mm: 677.0601336302896
    image_distance_mm: 16.387256751657592
    f_number: 8.0
    source: sphere
    entities:
      floor_right: {image_mean_mm: 5.769844377325521e-08, image_sd_mm: 0.0005596511167199926, object_per_image: 42.38679542631312,
        mse_mm2: 3.1320937577504525e-07, dL_mm: 0.0029490316204089507, image_length_px: 1025.7501288378721, binding: focus,
        margin: -0.42036635322531085, sigma_px: 0.10006021496356253}
  - index: 6
    cam_T_part:
    - [-9.61481343191782e-17, -5.5511151231257815e-17, 0.9999999999999999, -149.99999999999997]
    - [-0.8660254037844387, -0.4999999999999999, -1.1102230246251564e-16, 124.10254037844389]
    - [0.49999999999999983, -0.8660254037844386, 0.0, 607.078063283833]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-3.1235893748252894, -1.954874676207455, -2.0851422338787664, -2.243168394635266, 2.635997157565078, -4.712388977881685]
    focus_distance_mm: 606.6249833710257
    image_distance_mm: 16.43343916564258
    f_number: 8.0
    source: sphere
    entities:
      height: {image_mean_mm: 8.765294980700714e-08, image_sd_mm: 0.0006676572728917349, object_per_image: 37.94237895523957,
        mse_mm2: 4.4576624172826826e-07, dL_mm: 0.003294469230499732, image_length_px: 1527.8697880578795, binding: focus,
        margin: -0.38686416074445107, sigma_px: 0.1000183195315444}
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
  tour_cost: 12.603090795266647
  motion:
    model_digest: sha256:3670c8f92b21483b7bc5055e1dcabfe3
    robot_model: ur5e
    clearance_mm: 5.0
    home_joints_rad: [-1.5652934590182306, -1.8263206506219856, -1.3002297116536055, -1.5858386035068186, 1.570798980344513,
      0.005502867776685516]
    moves:
    - to: 0
      from: [home, 6]
      strategy: direct
      via: []
      min_clearance_mm: 100.50051780384126
      nearest: [upper_arm, table]
      samples: 141
    - to: 1
      from: [0]
      strategy: direct
      via: []
      min_clearance_mm: 92.20023622511985
      nearest: [shoulder, part]
      samples: 75
    - to: 2
      from: [1]
      strategy: direct
      via: []
      min_clearance_mm: 92.630812733314
      nearest: [shoulder, part]
      samples: 20
    - to: 3
      from: [2]
      strategy: direct
      via: []
      min_clearance_mm: 100.51425605907008
      nearest: [upper_arm, table]
      samples: 34
    - to: 4
      from: [3]
      strategy: direct
      via: []
      min_clearance_mm: 92.2033021378063
      nearest: [shoulder, part]
      samples: 59
    - to: 5
      from: [4]
      strategy: direct
      via: []
      min_clearance_mm: 93.45691038064476
      nearest: [upper_arm, part]
      samples: 106
    - to: 6
      from: [5]
      strategy: direct
      via: []
      min_clearance_mm: 100.64570331520997
      nearest: [upper_arm, table]
      samples: 35
    settings:
    - index: 0
      branches: 4
      free_branches: 4
      clearance_mm: 100.93499727236059
      nearest: [upper_arm, table]
      limit_margin_rad: 4.590527370854396
    - index: 1
      branches: 8
      free_branches: 2
      clearance_mm: 100.73624110819901
      nearest: [upper_arm, table]
      limit_margin_rad: 3.3485291109456803
    - index: 2
      branches: 8
      free_branches: 3
      clearance_mm: 100.93788199154409
      nearest: [upper_arm, table]
      limit_margin_rad: 3.3955870961051957
    - index: 3
      branches: 8
      free_branches: 4
      clearance_mm: 100.56886504348157
      nearest: [upper_arm, table]
      limit_margin_rad: 3.9267423203583247
    - index: 4
      branches: 8
      free_branches: 2
      clearance_mm: 100.89573570861762
      nearest: [upper_arm, table]
      limit_margin_rad: 3.987290315792002
    - index: 5
      branches: 6
      free_branches: 4
      clearance_mm: 100.90128349898339
      nearest: [upper_arm, table]
      limit_margin_rad: 4.278633099579252
    - index: 6
      branches: 8
      free_branches: 2
      clearance_mm: 101.38846569651196
      nearest: [upper_arm, table]
      limit_margin_rad: 4.198043074126124
    view_choice:
      candidates_checked: 10
      settings_refused: 0
      covers_refused:
      - candidates: [4209, 4557, 4607, 7180, 7499, 8319, 3364]
        moves: ['every later part: the move from setting 6 arrives at setting 0 with joint 6 +1 turn (against the first part''s
            joints), and from there the move from setting 0 to setting 1 fails: no inverse kinematics within the joint limits
            on the line (out of reach or at a joint limit) at 46 % of the path (from the home pose''s best IK branch; the
            other 1 free branches fail too)', 'move from setting 5 to setting 6: no inverse kinematics within the joint limits
            on the line (out of reach or at a joint limit) at 54 % of the path, and no via-point (retreat, transit height,
            through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other 1 free branches fail too)',
          'move from setting 3 to setting 4: no inverse kinematics within the joint limits on the line (out of reach or at
            a joint limit) at 53 % of the path, and no via-point (retreat, transit height, through home, 40 sampled) avoids
            it (from the home pose''s best IK branch; the other 1 free branches fail too)', 'move from setting 5 to setting
            6: contact: cable / forearm at 69 % of the path, and no via-point (retreat, transit height, through home, 40 sampled)
            avoids it (from the home pose''s best IK branch; the other 1 free branches fail too)', 'move from setting 2 to
            setting 3: no inverse kinematics within the joint limits on the line (out of reach or at a joint limit) at 19
            % of the path, and no via-point (retreat, transit height, through home, 40 sampled) avoids it (from the home pose''s
            best IK branch; the other 1 free branches fail too)', 'move from setting 3 to setting 4: no inverse kinematics
            within the joint limits on the line (out of reach or at a joint limit) at 33 % of the path, and no via-point (retreat,
            transit height, through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other 1 free branches
            fail too)']
      - candidates: [4557, 4607, 7180, 7499, 8319, 9956, 3364]
        moves: ['move from setting 4 to setting 5: contact: cable / forearm at 19 % of the path, and no via-point (retreat,
            transit height, through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other 1 free branches
            fail too)', 'move from setting 1 to setting 2: contact: cable / forearm at 69 % of the path, and no via-point
            (retreat, transit height, through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other
            1 free branches fail too)', 'move from setting 2 to setting 3: no inverse kinematics within the joint limits on
            the line (out of reach or at a joint limit) at 53 % of the path, and no via-point (retreat, transit height, through
            home, 40 sampled) avoids it (from the home pose''s best IK branch; the other 1 free branches fail too)', 'move
            from setting 2 to setting 3: contact: cable / forearm at 32 % of the path, and no via-point (retreat, transit
            height, through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other 1 free branches fail
            too)', 'move from setting 5 to setting 6: no inverse kinematics within the joint limits on the line (out of reach
            or at a joint limit) at 45 % of the path, and no via-point (retreat, transit height, through home, 40 sampled)
            avoids it (from the home pose''s best IK branch; the other 1 free branches fail too)', 'every later part: the
            move from setting 6 arrives at setting 0 with joint 1 -1 turn (against the first part''s joints), and from there
            the move from setting 3 to setting 4 fails: no inverse kinematics within the joint limits on the line (out of
            reach or at a joint limit) at 53 % of the path (from the home pose''s best IK branch; the other 1 free branches
            fail too)']
      - candidates: [4557, 4607, 7180, 7499, 8319, 10376, 3364]
        moves: ['move from setting 2 to setting 3: contact: cable / forearm at 100 % of the path, and no via-point (retreat,
            transit height, through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other 1 free branches
            fail too)', 'move from setting 1 to setting 2: contact: cable / forearm at 69 % of the path, and no via-point
            (retreat, transit height, through home, 40 sampled) avoids it (from the home pose''s best IK branch; the other
            1 free branches fail too)', 'move from setting 1 to setting 2: contact: cable / forearm at 86 % of the path, and
            no via-point (retreat, transit height, through home, 40 sampled) avoids it (from the home pose''s best IK branch;
            the other 1 free branches fail too)', 'move from setting 3 to setting 4: contact: cable / forearm at 93 % of the
            path, and no via-point (retreat, transit height, through home, 40 sampled) avoids it (from the home pose''s best
            IK branch; the other 1 free branches fail too)', 'move from home to setting 0: contact: cable / forearm at 94
            % of the path, and no via-point (retreat, transit height, through home, 40 sampled) avoids it (from the home pose''s
            best IK branch; the other 1 free branches fail too)', 'move from setting 2 to setting 3: contact: cable / forearm
            at 75 % of the path, and no via-point (retreat, transit height, through home, 40 sampled) avoids it (from the
            home pose''s best IK branch; the other 1 free branches fail too)']
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:1a082f880f0f646a3a30ecd268a9e1d6a0a2629756c8f04990ba7ceb0580894d
