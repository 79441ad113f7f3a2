# config/cells/sim_fiducial.yaml for the pocket block (config/recipes/pocket_block.yaml, 400 x 300 x
# 200 mm, its pocket floor 100 mm down): sim_fiducial's markers lie under this block's footprint or
# beside it at z = 0 only, and the views into the pocket saw too few of them, too far below the
# floor edges (its plan left 5 of 10 entities unmeasurable). Here the markers ring the footprint
# 55 mm out on the fixture plate and, on posts 40 mm from the block's sides, at its rim height
# (z 200), where views into the pocket see them near the entities' depth. The fixture (and home)
# are 110 mm further out than sim_fiducial's, as config/cells/sim_motion.yaml's (sim.yaml's puts
# this block's corner inside the shoulder's swing). Otherwise sim_fiducial.yaml: an arm whose
# per-pose systematic error is 10 x a UR5e's repeatability (issue 17 item 5's proof), every
# setting's camera pose from the markers it sees (docs/commissioning.md section 8).
# Format: docs/drivers.md. Units: mm, rad, seconds (suffix _s), microseconds (_us).
name: sim_fiducial_pocket

robot:
  backend: sim
  move_timeout_s: 30.0

lens:
  backend: sim
  calibration:                  # per-lens table: [encoder counts, focus distance mm], monotone
    focus:
      - [0, 250.0]
      - [200, 280.0]
      - [400, 320.0]
      - [600, 375.0]
      - [800, 450.0]
      - [1000, 570.0]
      - [1200, 800.0]
      - [1400, 1400.0]
      - [1520, 3000.0]
    aperture:                   # [controller step, f-number], f-number increasing
      - [0, 2.8]
      - [8, 3.5]
      - [16, 4.0]
      - [24, 5.6]
      - [32, 8.0]
      - [40, 11.0]
      - [48, 16.0]
      - [56, 22.0]
      - [64, 32.0]
  sim:                          # the simulated lens
    focus_range_counts: 1520
    aperture_max_step: 64
    lens_id: "25mm,f28"
    serial: "10342"
    move_s_per_1000_counts: 0.0
    learn_s: 0.0

camera:
  backend: sim                  # no camera emulator: the in-process (rendering) camera
  exposure_us: 2000            # mid-grey at f/8 for the rendering camera (sim/render.py SensorModel)
  gain_db: 0.0
  capture_timeout_s: 2.0
  intrinsics:                   # seed 000 sec. 6: 512 x 480 px, r_x 0.01 mm, r_y 0.013 mm, f 25 mm
    pixel_pitch_mm: [0.01, 0.013]
    width_px: 512
    height_px: 480
    focal_length_mm: 25.0
  sim:
    pattern: checker
    noise_dn: 1.0
    seed: 7

plc:
  backend: sim
  heartbeat_period_s: 0.5       # the station toggles 'heartbeat' this often while it runs
  repeated_part_id: reinspect   # a part id the results store already holds: reinspect | report_stored
  signals:                      # the verdict handshake (docs/drivers.md); every signal is required
    # PLC-owned (station reads): ONE block of input registers, so trigger, part present,
    # acknowledge and part id come in one Modbus request (one consistent read)
    part_present:  {table: input_register, address: 0}
    start:         {table: input_register, address: 1}
    ack:           {table: input_register, address: 2}
    part_id:       {table: input_register, address: 3, width: 2}
    # station-owned (station writes)
    busy:          {table: coil, address: 0}
    result_valid:  {table: coil, address: 1}
    pass:          {table: coil, address: 2}
    fail:          {table: coil, address: 3}
    heartbeat:     {table: coil, address: 4}
    result_code:   {table: holding_register, address: 0}
    part_id_out:   {table: holding_register, address: 1, width: 2}   # the part id, echoed with the verdict
    inspection_id: {table: holding_register, address: 3, width: 2}   # the inspection's id (results store)
  sim:
    feeder:                     # the simulated PLC presents parts 1001, 1002, ...
      parts: 5
      first_part_id: 1001
      result_timeout_s: 300.0     # a gauge study's part takes 3 looks per setting: the pocket block's 7 settings
                                  # took over 60 s on a loaded 2-core machine and the PLC withdrew the part
      ack_timeout_s: 5.0
      interval_s: 0.1

home_pose: [-130.0, -600.0, 480.0, 0.0, 3.14159, 0.0]   # x y z mm, rotation vector rad (UR base)
tcp_T_cam: [0.0, 0.0, 60.0, 0.0, 0.0, 0.0]             # hand-eye (camera in the tool frame)
base_T_part: [-130.0, -600.0, 0.0, 0.0, 0.0, 0.0]      # fixture pose in the base frame
pose_tolerance: {translation_mm: 0.2, rotation_rad: 0.002}
camera_body: {size_mm: [60.0, 60.0, 110.0]}
robot_error:                     # random repeatability as a UR5e (sd 0.01 mm, 3.3e-5 rad), and a per-pose
  translation_sd_mm: 0.01        #   systematic error 10 x its +-0.03 mm repeatability: 0.3 mm per axis, and
  rotation_sd_rad: 3.3e-5        #   5.8e-4 rad (sim.yaml's rotation/translation ratio); the arm's own
  systematic_translation_sd_mm: 0.3     #   figures would move lengths by ~0.1 mm
  systematic_rotation_sd_rad: 5.8e-4
  seed: 0
fiducials:                       # ArUco markers on the fixture (drivers/fiducial_schema.py): pose in the part frame
  dictionary: DICT_4X4_50          #   (x y z mm, rotation vector), z out of the printed face
  min_corners: 8                   # each setting must see >= 2 markers (planner/fiducial_view.py), each image show them
  on_too_few: fail                 # an image with fewer: its entities fail (the part is re-measured or rejected)
  corner_sd_px: 0.05               # as sim_fiducial.yaml (rendered markers, edge-line corners)
  markers:                         # 25 mm squares printed flat (face up); the first 16 on the fixture plate, 55 mm
                                   # out from the 400 x 300 mm footprint, the last 16 on thin posts 40 mm from the
                                   # block's sides at its rim height (z 200; the posts are not modelled)
    - {id: 0, size_mm: 25, pose: [-55, -55, 0, 0, 0, 0]}
    - {id: 1, size_mm: 25, pose: [100, -55, 0, 0, 0, 0]}
    - {id: 2, size_mm: 25, pose: [200, -55, 0, 0, 0, 0]}
    - {id: 3, size_mm: 25, pose: [300, -55, 0, 0, 0, 0]}
    - {id: 4, size_mm: 25, pose: [455, -55, 0, 0, 0, 0]}
    - {id: 5, size_mm: 25, pose: [-55, 355, 0, 0, 0, 0]}
    - {id: 6, size_mm: 25, pose: [100, 355, 0, 0, 0, 0]}
    - {id: 7, size_mm: 25, pose: [200, 355, 0, 0, 0, 0]}
    - {id: 8, size_mm: 25, pose: [300, 355, 0, 0, 0, 0]}
    - {id: 9, size_mm: 25, pose: [455, 355, 0, 0, 0, 0]}
    - {id: 10, size_mm: 25, pose: [-55, 75, 0, 0, 0, 0]}
    - {id: 11, size_mm: 25, pose: [-55, 150, 0, 0, 0, 0]}
    - {id: 12, size_mm: 25, pose: [-55, 225, 0, 0, 0, 0]}
    - {id: 13, size_mm: 25, pose: [455, 75, 0, 0, 0, 0]}
    - {id: 14, size_mm: 25, pose: [455, 150, 0, 0, 0, 0]}
    - {id: 15, size_mm: 25, pose: [455, 225, 0, 0, 0, 0]}
    - {id: 16, size_mm: 25, pose: [100, -40, 200, 0, 0, 0]}
    - {id: 17, size_mm: 25, pose: [150, -40, 200, 0, 0, 0]}
    - {id: 18, size_mm: 25, pose: [200, -40, 200, 0, 0, 0]}
    - {id: 19, size_mm: 25, pose: [250, -40, 200, 0, 0, 0]}
    - {id: 20, size_mm: 25, pose: [300, -40, 200, 0, 0, 0]}
    - {id: 21, size_mm: 25, pose: [100, 340, 200, 0, 0, 0]}
    - {id: 22, size_mm: 25, pose: [150, 340, 200, 0, 0, 0]}
    - {id: 23, size_mm: 25, pose: [200, 340, 200, 0, 0, 0]}
    - {id: 24, size_mm: 25, pose: [250, 340, 200, 0, 0, 0]}
    - {id: 25, size_mm: 25, pose: [300, 340, 200, 0, 0, 0]}
    - {id: 26, size_mm: 25, pose: [-40, 75, 200, 0, 0, 0]}
    - {id: 27, size_mm: 25, pose: [-40, 150, 200, 0, 0, 0]}
    - {id: 28, size_mm: 25, pose: [-40, 225, 200, 0, 0, 0]}
    - {id: 29, size_mm: 25, pose: [440, 75, 200, 0, 0, 0]}
    - {id: 30, size_mm: 25, pose: [440, 150, 200, 0, 0, 0]}
    - {id: 31, size_mm: 25, pose: [440, 225, 200, 0, 0, 0]}
obstacles: []
