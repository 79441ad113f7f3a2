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
  - [-0.3548254132038038, -0.9320324238132275, -0.07358319852785832, 225.02172801682184]
  - [-0.9126150816504519, 0.36237489008048046, -0.18925684078336177, -248.483476836595]
  - [0.20305821551685357, -2.2543990620610807e-17, -0.9791666666666666, 807.1704287708334]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 1122
  aperture_step: 32
  entities:
    e4: {mean_mm: 2.422367264677611e-06, sd_mm: 0.0452646444161125, p_planned: 0.97284133660434}
    e5: {mean_mm: 3.1341420379483886e-06, sd_mm: 0.04518778252115621, p_planned: 0.9943292247026463}
- index: 1
  base_T_tcp:
  - [-0.8660254037844384, 0.0, -0.5000000000000004, 444.3946870000002]
  - [0.5000000000000004, 0.0, -0.8660254037844384, -14.734460789040739]
  - [0.0, -1.0, 0.0, 37.5]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 875
  aperture_step: 32
  entities:
    e7: {mean_mm: 1.178515410465434e-06, sd_mm: 0.030782913016671545, p_planned: 0.9851664099329571}
- index: 2
  base_T_tcp:
  - [0.02554031464639072, 0.14578576147309477, 0.9889864529302075, -522.745256398049]
  - [-0.9996737929583647, 0.0037246292192653113, 0.0252672675494529, -503.8664079411548]
  - [0.0, -0.9893091725486473, 0.14583333333333326, 32.46821629166672]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 875
  aperture_step: 32
  entities:
    e6: {mean_mm: 1.1784452577525743e-06, sd_mm: 0.03116791018382094, p_planned: 0.9838859057497802}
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
  - [-0.9320324238132276, 0.3548254132038035, -0.07358319852785827, -22.81357144124875]
  - [0.3623748900804802, 0.912615081650452, -0.18925684078336177, -407.2161321198559]
  - [0.0, -0.20305821551685357, -0.9791666666666666, 578.3026369375]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 607
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.4362193428437195e-06, sd_mm: 0.03049398691718425, p_planned: 0.9989594797597544}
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
        setting: 4
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9989594797597544
        u95_mm: 0.0486205860520419
        tur: 8.226967884999432
        predicted_cg: 1.075315304355251
        mean_mm: 2.4362193428437195e-06
        sd_mm: 0.024798927866702087
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.023075554995340718, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.005197439773611594, fiducial_pose: 0.007449309014571742}
        shared_sd_mm: 0.005197439773611594
        independent_sd_mm: 0.024248163706507214
        process_sd_mm: 0.15
        false_reject_rate: 0.004585129346008493
        false_accept_rate: 0.00018046722991886896
        p_conforming: 0.9923240712844806
        p_accept: 0.9879546042944025
      e2:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9982706938416696
        u95_mm: 0.07687264559227923
        tur: 6.504264243121326
        predicted_cg: 0.8499503913241827
        mean_mm: 3.3569072307342354e-06
        sd_mm: 0.03921797515899907
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.035697696337276826, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.01518737467409593, fiducial_pose: 0.005750452355430042}
        shared_sd_mm: 0.01518737467409593
        independent_sd_mm: 0.03615789299835512
        process_sd_mm: 0.2
        false_reject_rate: 0.009393241294684676
        false_accept_rate: 0.00031526518197983627
        p_conforming: 0.987650665695188
        p_accept: 0.9786886898594369
      e3:
        setting: 3
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9973637121331784
        u95_mm: 0.0806999589742914
        tur: 6.195790014704779
        predicted_cg: 0.8098906564323255
        mean_mm: 3.208458003351888e-06
        sd_mm: 0.04115781935325818
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.03827000566313821, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.013978003045637896, fiducial_pose: 0.005829939220518532}
        shared_sd_mm: 0.013978003045637896
        independent_sd_mm: 0.03871151669428067
        process_sd_mm: 0.2
        false_reject_rate: 0.009820870929469542
        false_accept_rate: 0.0003277138240988141
        p_conforming: 0.987650665695188
        p_accept: 0.9782787898080896
      e4:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000565
        probability: 0.97284133660434
        u95_mm: 0.09049863664882069
        tur: 4.419956087871215
        predicted_cg: 0.5775788459094173
        mean_mm: 2.422367264677611e-06
        sd_mm: 0.046169742634322254
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.04388254471498796, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.013957649987674039, fiducial_pose: 0.003339372857022558}
        shared_sd_mm: 0.013957649987674039
        independent_sd_mm: 0.04400942105664578
        process_sd_mm: 0.15
        false_reject_rate: 0.011836640664044789
        false_accept_rate: 0.0002990796790814386
        p_conforming: 0.9923240712844806
        p_accept: 0.9808773675094857
      e5:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999735
        probability: 0.9943292247026463
        u95_mm: 0.08814152304224981
        tur: 5.672695260329569
        predicted_cg: 0.7413956149683778
        mean_mm: 3.1341420379483886e-06
        sd_mm: 0.04496025153150532
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.042684447620321114, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.012887891039057884, fiducial_pose: 0.005776193702574446}
        shared_sd_mm: 0.012887891039057884
        independent_sd_mm: 0.043073500929708484
        process_sd_mm: 0.2
        false_reject_rate: 0.010879144154258124
        false_accept_rate: 0.0003517290549814693
        p_conforming: 0.987650665695188
        p_accept: 0.9772576007840225
      e6:
        setting: 2
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9838859057497802
        u95_mm: 0.06970285582543538
        tur: 4.303984341062343
        predicted_cg: 0.5625386916250869
        mean_mm: 1.1784452577525743e-06
        sd_mm: 0.03555311003092624
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.030187214565734092, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.01767119955218364, fiducial_pose: 0.006362736519799039}
        shared_sd_mm: 0.01767119955218364
        independent_sd_mm: 0.03085048361465429
        process_sd_mm: 0.075
        false_reject_rate: 0.0007956163933615266
        false_accept_rate: 3.963938075716436e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9991455889259786
      e7:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9851664099329571
        u95_mm: 0.06039409892581707
        tur: 4.967372729055769
        predicted_cg: 0.6491065415926204
        mean_mm: 1.178515410465434e-06
        sd_mm: 0.030811582873481517
        budget: {robot_repeatability: 0.0, robot_systematic: 0.0, localisation: 0.02981153970415366, quantization: 0.0, lens: 0.0,
          calibration: 0.0, part_form: 0.007240306519686882, fiducial_pose: 0.0028642103864885576}
        shared_sd_mm: 0.007240306519686882
        independent_sd_mm: 0.029948816348403472
        process_sd_mm: 0.075
        false_reject_rate: 0.000404050654857198
        false_accept_rate: 3.6591921719133066e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9995368253248873
    false_reject_rate: 0.04681740613724239
    false_accept_rate: 0.001368534983059333
    p_conforming: 0.9485551331128859
  candidates: 8184
  cover_optimal: true
  versions: {viper: 0.1.0, numpy: 2.4.6, scipy: 1.17.1, python: 3.11.7}
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.97284133660434
  unmeasured: []
  settings:
  - index: 0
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
  - index: 1
    cam_T_part:
    - [-0.8660254037844384, 0.5000000000000004, 0.0, 259.8076211353315]
    - [0.0, 0.0, -1.0, 37.5]
    - [-0.5000000000000004, -0.8660254037844384, 0.0, 638.7893740000002]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [3.0150910073455437, 0.9387201721917613, -1.8824772180908211, 0.9437570458990603, -2.7444955242357447, -3.141592653589793]
    focus_distance_mm: 488.57142857142856
    image_distance_mm: 16.541717049576782
    f_number: 8.0
    source: sphere
    entities:
      e7: {image_mean_mm: 3.857744781384495e-08, image_sd_mm: 0.0010076458991654443, object_per_image: 30.549335875000004,
        mse_mm2: 1.0153502595931561e-06, dL_mm: 0.002455045186804738, image_length_px: 711.6073005231118, binding: focus,
        margin: -0.24914867388187417, sigma_px: 0.20000854050843078}
  - index: 2
    cam_T_part:
    - [0.02554031464639072, -0.9996737929583647, 0.0, -3.8310471969586075]
    - [0.14578576147309477, 0.0037246292192653113, -0.9893091725486473, 89.4294176907586]
    - [0.9889864529302075, 0.0252672675494529, 0.14583333333333326, 324.0351560604689]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [0.5167907159730105, 0.186719371506066, 0.24468340102403907, 2.8758370163164173, 1.0852595150218765, -0.07786190836220319]
    focus_distance_mm: 488.57142857142856
    image_distance_mm: 16.541717049576782
    f_number: 8.0
    source: sphere
    entities:
      e6: {image_mean_mm: 3.816752893726093e-08, image_sd_mm: 0.0010094674368868338, object_per_image: 30.87559741396098,
        mse_mm2: 1.019024507591634e-06, dL_mm: 0.0024291027957919742, image_length_px: 704.0877668962238, binding: focus,
        margin: -0.19012638797883427, sigma_px: 0.20038886212479573}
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
  tour_cost: 12.082172575066474
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:ec568f775bb9609d7e5f4505c2637a1a799c642dcfd5ba2b3d4313dbd1796469
