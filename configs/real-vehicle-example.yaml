# An example for a real vehicle: conservative limits; the app never arms or takes off
# (the pilot takes off and switches to a mode listed in safety.engage_modes; the operator
# engages over MQTT). Copy it, then set the camera to your lens and mount.
# Fly with COM_OBL_RC_ACT 5 (Hold) and an RC transmitter in reach at all times.
# Relative paths resolve against this file's folder.
version: 1
vehicle_id: drone1

source:
  type: opencv
  uri: 0                       # the first V4L2 camera
  backend: v4l2
  width_px: 640
  height_px: 480
  fps: 30
  stall_timeout_s: 0.5

tracker:
  # The shipped checkpoint: SiamAPN on NanoTrack v2's backbone, its heads trained on real
  # aerial crops (research use only, docs/model-card.md); or give your own weights here.
  type: siamapn
  # weights: PATH             # unset: the shipped weights/siamapn-mobile.pt
  device: cpu
  precision: auto             # bf16 on a CPU with native bf16 (AMX, AVX512-BF16)
  # packed_graph: true        # bf16 on a CPU: prepacked oneDNN convs (docs/tracker.md)
  # lost_score: unset: the threshold calibrated with the weights (docs/model-card.md)
  lost_after_frames: 3

camera:
  width_px: 640
  height_px: 480
  hfov_deg: 78.0
  pitch_down_deg: 25.0
  stabilised: true

estimator:
  target_height_m: 1.7
  max_target_speed_m_s: 6.0

controller:
  follow_distance_m: 14.0        # camera pitched 25 deg: height ~ distance * tan(25)
  follow_height_m: 7.5
  speed_compensation: true       # divide by the speed ratio measured in flight (at most
  max_speed_compensation: 1.3    # this factor); max_speed_m_s below still bounds it
  forward:
    kp_per_s: 0.4
    ki_per_s2: 0.02
    kd: 0.1
    max_speed_m_s: 3.0
    max_accel_m_s2: 1.0
  vertical:
    kp_per_s: 0.5
    max_speed_m_s: 1.0
    max_accel_m_s2: 0.8
  yaw:
    kp_per_s: 1.0
    kd: 0.05
    max_rate_deg_s: 30.0
    max_accel_deg_s2: 60.0
  right_max_speed_m_s: 2.0
  right_max_accel_m_s2: 1.0

safety:
  max_horizontal_speed_m_s: 3.0
  max_vertical_speed_m_s: 1.0
  max_yaw_rate_deg_s: 30.0
  max_horizontal_accel_m_s2: 1.5
  max_vertical_accel_m_s2: 1.0
  max_yaw_accel_deg_s2: 60.0
  min_height_m: 4.0
  max_height_m: 30.0
  geofence_radius_m: 80.0
  max_target_distance_m: 30.0
  confirm_frames: 10
  confirm_min_score: 0.6
  lost_hold_s: 2.0
  lost_action: rtl
  lost_abort_s: 30.0
  camera_stall_s: 0.3
  camera_stall_hold_s: 1.0
  min_battery_pct: 30.0
  engage_modes: [HOLD, POSCTL]

flight:
  url: serial:///dev/ttyACM0:921600
  allow_arm: false
  allow_takeoff: false
  land_on_exit: false

mqtt:
  enabled: true
  host: 127.0.0.1
  port: 8883
  username: follow
  password_env: SIAMFOLLOW_MQTT_PASSWORD
  tls:
    enabled: true
    ca_file: /etc/siamfollow/ca.crt
  on_broker_lost: hold

recorder:
  enabled: true
  out_dir: ../runs
  max_total_mb: 4000
