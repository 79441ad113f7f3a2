# Hardware-in-the-loop cell on loopback: the REAL drivers (ur_rtde, pyserial,
# pymodbus, Aravis) talk to the wire-level emulators started by
#   viper sim up --cell config/cells/hil.yaml
# Check every link with
#   viper sim check --cell config/cells/hil.yaml
# Format: docs/drivers.md. Units: mm, rad, seconds (suffix _s), microseconds (_us).
name: hil

robot:
  backend: ur_rtde
  host: 127.0.0.2               # UR emulator binds here (RTDE 30004, script 30003, dashboard 29999)
  connect_timeout_s: 5.0
  move_timeout_s: 30.0

lens:
  backend: ef232
  port: socket://127.0.0.1:5601 # serial-over-Ethernet URL; a device path (/dev/ttyUSB0) also works
  baudrate: 115200
  timeout_s: 1.0
  move_timeout_s: 10.0
  learn_timeout_s: 30.0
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
  sim:                          # the emulated lens (used by viper sim up)
    focus_range_counts: 1520
    aperture_max_step: 64
    lens_id: "25mm,f28"
    serial: "10342"
    move_s_per_1000_counts: 0.05
    learn_s: 0.2

camera:
  backend: genicam              # GenICam over GigE Vision (Aravis): drivers/genicam_camera.py
  exposure_us: 2000             # ExposureTime: mid-grey at f/8 for the rendering emulator (sim/render.py SensorModel)
  exposure_f_number: 8.0        # exposure_us is for f/8: each setting gets exposure_us x (N / 8)^2 at its f-number N
  gain_db: 0.0                  # Gain (dB)
  capture_timeout_s: 30.0       # software trigger -> frame; the emulator renders the 5 MP frame first
  genicam:
    device: VIPER-HIL-CAM       # serial number, user id (DeviceUserID), device id, IP or MAC address
    pixel_format: Mono8         # Mono8 | Mono12 | Mono16
    packet_resend: true         # GigE: ask for lost stream packets again
  intrinsics:                   # the example recipes' camera: 5 MP, 3.45 um pixels, 16 mm lens
    pixel_pitch_mm: [0.00345, 0.00345]
    width_px: 2448
    height_px: 2048
    focal_length_mm: 16.0
  sim:                          # the emulated camera (viper sim up): a GigE Vision camera on loopback
    interface: lo
    scene_port: 29991           # a run hands the emulator its scene here (the part it renders: sim/gige_scene.py)

plc:
  backend: modbus
  host: 127.0.0.1
  port: 5502
  device_id: 1
  timeout_s: 1.0
  retries: 0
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
    feeder:                     # the emulated PLC presents parts 1001, 1002, ...
      parts: 3
      first_part_id: 1001
      result_timeout_s: 300.0   # a part withdrawn without a verdict after this (the camera emulator renders 5 MP frames)
      ack_timeout_s: 5.0
      interval_s: 0.5
      heartbeat_timeout_s: 2.0  # the PLC's watchdog: a heartbeat frozen this long is a station fault

home_pose: [-130.0, -490.0, 480.0, 0.0, 3.14159, 0.0]   # x y z mm, rotation vector rad (UR base)
tcp_T_cam: [0.0, 0.0, 60.0, 0.0, 0.0, 0.0]             # hand-eye (camera in the tool frame)
base_T_part: [-130.0, -490.0, 0.0, 0.0, 0.0, 0.0]      # fixture pose in the base frame
pose_tolerance: {translation_mm: 0.2, rotation_rad: 0.002}
camera_body: {size_mm: [60.0, 60.0, 110.0]}
robot_error:                     # positioning error of every move, per axis, applied by the emulator:
  translation_sd_mm: 0.05        #   a UR5e-class arm with hand-eye and fixture uncertainty, as the
  rotation_sd_rad: 0.0001        #   example recipes assume (0.0025 mm^2, 1e-8 rad^2). The seeds'
                                 #   0.1732 mm / 0.01732 rad moves the image by dozens of pixels.
  seed: 0
obstacles: []
