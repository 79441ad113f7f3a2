# The default in-process simulated cell (config/cells/sim.yaml) with a collision model:
# every setting and move of a plan is checked against it (docs/motion.md, issue 20) and
# `viper run` takes only plans checked against it (config/plans/sim_motion/ holds the example
# recipes' plans for it; config/plans/stepped_block.yaml, made on sim.yaml, is refused here).
# The fixture (base_T_part) and home pose are 110 mm further out than sim.yaml's, where an
# integrator would put them: sim.yaml's fixture puts the pocket block's corner 190 mm from the
# base axis, inside the shoulder's swing (its envelope reaches 208 mm); here the nearest part
# edge is 300 mm out. The pocket block still does not plan here (docs/motion.md, known limits).
# Format: docs/drivers.md. Units: mm, rad, seconds (suffix _s), microseconds (_us).
name: sim_motion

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
base_T_part: [-130.0, -600.0, 0.0, 0.0, 0.0, 0.0]      # fixture pose in the base frame (sim.yaml: y -490)
pose_tolerance: {translation_mm: 0.2, rotation_rad: 0.002}
camera_body: {size_mm: [60.0, 60.0, 110.0]}
robot_error:                     # positioning error of every move, per axis, applied by the sim robot:
  translation_sd_mm: 0.01        #   random repeatability: UR5e ISO 9283 +-0.03 mm (sd 0.01 mm; 0.01 mm
  rotation_sd_rad: 3.3e-5        #   over a 300 mm lever in rotation), drawn at every move, plus
  systematic_translation_sd_mm: 0.049   # a per-pose systematic part (kinematics, hand-eye, fixture),
  systematic_rotation_sd_rad: 9.4e-5    # the same at every return to a pose: in total the example
                                 #   recipes' 0.0025 mm^2 and 1e-8 rad^2. The seeds' 0.1732 mm / 0.01732 rad
                                 #   moves the image by dozens of pixels.
  seed: 0
obstacles: []
collision:                       # the collision model every setting and move is checked against
  robot_model: ur5e              #   (docs/motion.md; planner/collision/): the arm's link envelopes,
  clearance_mm: 5.0              #   the camera body, the table top at z = 0 and the part, each link
  table_z_mm: 0.0                #   kept this far from them; fixtures: boxes around the part, if any
  fixtures: []
  camera_cable:                  # the camera cable's bend (tool frame): it leaves the camera body's
    exit_mm: [0.0, 30.0, 20.0]   #   side face near its back (20 mm out from the flange), sideways,
    direction: [0.0, 1.0, 0.0]   #   and bends back along the wrist at its minimum bend radius
    bend_toward: [0.0, 0.0, -1.0]   # (a GigE cable's: about 6x its 8 mm diameter, rounded up)
    bend_radius_mm: 50.0
    diameter_mm: 8.0
