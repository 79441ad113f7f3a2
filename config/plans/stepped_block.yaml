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
  - [-0.36421199459634473, 0.5540482460018933, -0.7485854420801794, -162.5571552517804]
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
- index: 2
  base_T_tcp:
  - [0.9996106940463501, 0.02754936849755672, -0.004415047401826217, -47.08234180275606]
  - [0.026837328397527848, -0.9061173676365899, 0.4221742221782619, -662.4502230470226]
  - [0.007630082087224782, -0.42212835531710374, -0.9065039622001767, 519.0041960473982]
  - [0.0, 0.0, 0.0, 1.0]
  focus_counts: 507
  aperture_step: 32
  entities:
    e1: {mean_mm: 2.459474665297074e-06, sd_mm: 0.030253789762947843, p_planned: 0.9990514924825955}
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
        setting: 2
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9990514924825955
        u95_mm: 0.06006679368568321
        tur: 6.65925339869338
        predicted_cg: 0.8702901349346648
        mean_mm: 2.459474665297074e-06
        sd_mm: 0.03064112253630063
        budget: {robot_repeatability: 0.004321655178188436, robot_systematic: 0.02116052941820237, localisation: 0.021186011539157532,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.004856603402533845}
        shared_sd_mm: 0.021710702472930516
        independent_sd_mm: 0.02162229840734974
        process_sd_mm: 0.15
        false_reject_rate: 0.008376516953910453
        false_accept_rate: 0.00020173858670918397
        p_conforming: 0.9923240712844806
        p_accept: 0.9842135904643019
        part_form_uncorrected_mm: 0.010528849652171775
        corner_correction:
          neighbours: [e2, e6]
          residual_mm: 0.004856603402533845
      e2:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9982695389011292
        u95_mm: 0.07856631700169882
        tur: 6.364050385474842
        predicted_cg: 0.8314062762741773
        mean_mm: 3.3569072307342354e-06
        sd_mm: 0.04009271313504112
        budget: {robot_repeatability: 0.003813329492393376, robot_systematic: 0.01745312328699407, localisation: 0.035700482564878615,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.003707856102240925}
        shared_sd_mm: 0.017842637398824756
        independent_sd_mm: 0.03590356440776819
        process_sd_mm: 0.2
        false_reject_rate: 0.00998587759205222
        false_accept_rate: 0.00032154955232723014
        p_conforming: 0.987650665695188
        p_accept: 0.9781096565961741
        part_form_uncorrected_mm: 0.01518737467409593
        corner_correction:
          neighbours: [e1, e6]
          residual_mm: 0.003707856102240925
      e3:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9973595583314758
        u95_mm: 0.08299706160966402
        tur: 6.024309659919104
        predicted_cg: 0.7872734842033874
        mean_mm: 3.208458003351888e-06
        sd_mm: 0.042340221031401934
        budget: {robot_repeatability: 0.003325157384919944, robot_systematic: 0.015877911045962374, localisation: 0.03827719163456631,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.00802410036955394}
        shared_sd_mm: 0.017790285155785717
        independent_sd_mm: 0.03842134915725632
        process_sd_mm: 0.2
        false_reject_rate: 0.010629581564379794
        false_accept_rate: 0.00033687470280749815
        p_conforming: 0.987650665695188
        p_accept: 0.9774892270898744
        part_form_uncorrected_mm: 0.013978003045637896
        corner_correction:
          neighbours: [e4, e6]
          residual_mm: 0.00802410036955394
      e4:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.4
        k: 0.25
        requirement_mm: 0.10000000000000564
        probability: 0.9955933379917441
        u95_mm: 0.07933559914083743
        tur: 5.04187280781627
        predicted_cg: 0.6590140028616666
        mean_mm: 2.426896955968229e-06
        sd_mm: 0.04046449172683857
        budget: {robot_repeatability: 0.004661367267393515, robot_systematic: 0.022806101180791998, localisation: 0.026296007330169475,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.020100957522790057}
        shared_sd_mm: 0.0304001109274544
        independent_sd_mm: 0.026705960875988987
        process_sd_mm: 0.15
        false_reject_rate: 0.013722935038383451
        false_accept_rate: 0.00024235443166191532
        p_conforming: 0.9923240712844806
        p_accept: 0.9789488269488815
        part_form_uncorrected_mm: 0.07732530784987947
        corner_correction:
          neighbours: [e3, e5, e6, e7]
          residual_mm: 0.020100957522790057
      e5:
        setting: 1
        basis: tolerance
        tolerance_mm: 0.5
        k: 0.25
        requirement_mm: 0.12499999999999734
        probability: 0.9993559460448358
        u95_mm: 0.07439050120823189
        tur: 6.721288227382868
        predicted_cg: 0.8784618015363467
        mean_mm: 3.206000280471098e-06
        sd_mm: 0.03794511414729301
        budget: {robot_repeatability: 0.003981643294743759, robot_systematic: 0.01950531762501197, localisation: 0.0307500690941762,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.009897173302277061}
        shared_sd_mm: 0.021872618842468508
        independent_sd_mm: 0.031006777204720715
        process_sd_mm: 0.2
        false_reject_rate: 0.010087738544369793
        false_accept_rate: 0.0003018158095401028
        p_conforming: 0.987650665695188
        p_accept: 0.9779893198160222
        part_form_uncorrected_mm: 0.01665230328207403
        corner_correction:
          neighbours: [e4, e7]
          residual_mm: 0.009897173302277061
      e6:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9932495212025505
        u95_mm: 0.061579117545748185
        tur: 4.871781408317923
        predicted_cg: 0.6367128613344942
        mean_mm: 1.2671250166128017e-06
        sd_mm: 0.03141133345112859
        budget: {robot_repeatability: 0.0023453329576747866, robot_systematic: 0.010979218981736838, localisation: 0.02530798279150924,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.014836914776036698}
        shared_sd_mm: 0.01845744536820593
        independent_sd_mm: 0.02541642342379595
        process_sd_mm: 0.075
        false_reject_rate: 0.0006223900665188004
        false_accept_rate: 3.615004899508065e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.999318455439544
        part_form_uncorrected_mm: 0.04350130466664171
        corner_correction:
          neighbours: [e1, e2, e3, e4]
          residual_mm: 0.014836914776036698
      e7:
        setting: 0
        basis: tolerance
        tolerance_mm: 0.3
        k: 0.25
        requirement_mm: 0.07500000000000007
        probability: 0.9919043441754225
        u95_mm: 0.06131547089570588
        tur: 4.892729283777056
        predicted_cg: 0.639474328928005
        mean_mm: 1.2689191330157818e-06
        sd_mm: 0.031275688632454376
        budget: {robot_repeatability: 0.0023718466938177528, robot_systematic: 0.01124719150401313, localisation: 0.025885313173609453,
          quantization: 0.0, lens: 0.0, calibration: 0.0, part_form: 0.013266283875730903}
        shared_sd_mm: 0.017392343275114564
        independent_sd_mm: 0.02599375107280235
        process_sd_mm: 0.075
        false_reject_rate: 0.000585794374765277
        false_accept_rate: 3.63954364619773e-06
        p_conforming: 0.9999371914097206
        p_accept: 0.9993550733715205
        part_form_uncorrected_mm: 0.05259884183754315
        corner_correction:
          neighbours: [e4, e5]
          residual_mm: 0.013266283875730903
    false_reject_rate: 0.05285191614799978
    false_accept_rate: 0.0012964588979159641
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
          - {g: -0.3469814891397396, cad_mm: 200.0, setting: 1, entity: e3}
          - {g: 0.1491076033701688, cad_mm: 200.0, setting: 1, entity: e5}
          - {g: -0.20278834314717714, cad_mm: 75.0, setting: 0, entity: e6}
          - {g: -0.08714379522700709, cad_mm: 75.0, setting: 0, entity: e7}
          part_form_mm: 0.07732530784987947
          residual_mm: 0.020100957522790057
        e6:
          neighbours:
          - {g: -0.07954033552692862, cad_mm: 150.0, setting: 2, entity: e1}
          - {g: 0.08543570301000612, cad_mm: 200.0, setting: 1, entity: e2}
          - {g: -0.15653790124485586, cad_mm: 200.0, setting: 1, entity: e3}
          - {g: -0.1457362291184678, cad_mm: 150.0, setting: 0, entity: e4}
          part_form_mm: 0.04350130466664171
          residual_mm: 0.014836914776036698
        e7:
          neighbours:
          - {g: -0.10077845820433137, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: 0.25189886193643923, cad_mm: 200.0, setting: 1, entity: e5}
          part_form_mm: 0.05259884183754315
          residual_mm: 0.013266283875730903
      '1':
        e2:
          neighbours:
          - {g: 0.09957608477898401, cad_mm: 150.0, setting: 2, entity: e1}
          - {g: 0.036660422846233755, cad_mm: 75.0, setting: 0, entity: e6}
          part_form_mm: 0.01518737467409593
          residual_mm: 0.003707856102240925
        e3:
          neighbours:
          - {g: -0.09039502671307277, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: -0.0452768273693713, cad_mm: 75.0, setting: 0, entity: e6}
          part_form_mm: 0.013978003045637896
          residual_mm: 0.00802410036955394
        e5:
          neighbours:
          - {g: 0.10507649199839876, cad_mm: 150.0, setting: 0, entity: e4}
          - {g: 0.07164746813565996, cad_mm: 75.0, setting: 0, entity: e7}
          part_form_mm: 0.01665230328207403
          residual_mm: 0.009897173302277061
      '2':
        e1:
          neighbours:
          - {g: 0.04106949251792002, cad_mm: 200.0, setting: 1, entity: e2}
          - {g: 0.08782664376383305, cad_mm: 75.0, setting: 0, entity: e6}
          part_form_mm: 0.010528849652171775
          residual_mm: 0.004856603402533845
  format: viper-plan/1
  recipe_name: stepped_block
  complete: true
  worst_probability: 0.9919043441754225
  unmeasured: []
  settings:
  - index: 0
    cam_T_part:
    - [-0.24239610762582842, -0.36421199459634473, 0.899218410621135, -12.902256580773717]
    - [-0.8324845590773594, 0.5540482460018933, -9.983329836384224e-17, 187.30902579240586]
    - [-0.4982103831772501, -0.7485854420801794, -0.43750000000000006, 522.3252952148813]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [2.5380975493965945, 0.5813373291277273, -2.4268211541688984, 0.24124878668594985, -2.6885039058728135, -0.037188059215461866]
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
  - index: 2
    cam_T_part:
    - [0.9996106940463501, 0.026837328397527848, 0.007630082087224782, -82.2173192105609]
    - [0.02754936849755672, -0.9061173676365899, -0.42212835531710374, 60.541916403822626]
    - [-0.004415047401826217, 0.4221742221782619, -0.9065039622001767, 483.6494842862174]
    - [0.0, 0.0, 0.0, 1.0]
    joints_rad: [-1.4469674210864865, -2.7661943397460442, 0.6380235672366887, -3.017626335841721, 1.6185771383226255, -3.056815929983407]
    focus_distance_mm: 347.24734138754246
    image_distance_mm: 16.772836391464025
    f_number: 8.0
    source: default:e1
    entities:
      e1: {image_mean_mm: 1.1328344911518688e-07, image_sd_mm: 0.0013934901227122393, object_per_image: 21.710803162395546,
        mse_mm2: 1.9418147349297115e-06, dL_mm: 0.004606001871603342, image_length_px: 2002.6095093926447, binding: focus,
        margin: -0.12053942946545704, sigma_px: 0.2000042487841549}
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
  tour_cost: 10.97930847767195
tcp_T_cam:
- [1.0, 0.0, 0.0, 0.0]
- [0.0, 1.0, 0.0, 0.0]
- [0.0, 0.0, 1.0, 60.0]
- [0.0, 0.0, 0.0, 1.0]
plan_digest: sha256:96f9693454c276ee00d8169cb9288382771bceb1d05759951045076c2f7edaf6
