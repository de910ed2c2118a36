# PX4 SITL without Gazebo, flown visually: MAVSDK listens where PX4 SITL sends its
# offboard/API link (UDP 14540), and the sim camera renders the scenario from the SITL's
# own telemetry pose, so the oracle tracker can stand in for a real camera.
# Set on the SITL first (see docs/control.md): COM_OBL_RC_ACT 5 (Hold on offboard loss)
# and COM_OF_LOSS_T 1.
# Relative paths resolve against this file's folder.
version: 1
vehicle_id: px4sitl

source:
  type: sim

tracker:                       # SiamAPN on the sim camera's frames, as in configs/sim.yaml
  type: siamapn                #   (--set tracker.type=oracle: the sim's true box instead)
  precision: auto
  lost_after_frames: 3

camera:
  from_scenario: true

controller:                    # keep the target near the image centre: for a camera
  follow_distance_m: 12.0        # pitched down by p, choose height ~ distance * tan(p)
  follow_height_m: 9.5

safety:
  max_horizontal_speed_m_s: 5.0
  max_vertical_speed_m_s: 1.5
  max_yaw_rate_deg_s: 45.0
  min_height_m: 3.0
  max_height_m: 40.0
  geofence_radius_m: 200.0
  max_target_distance_m: 40.0
  lost_hold_s: 3.0
  lost_action: none

flight:
  url: udpin://127.0.0.1:14540
  connect_timeout_s: 20.0
  health_timeout_s: 60.0
  allow_arm: true
  allow_takeoff: true
  takeoff_alt_m: 10.0
  land_on_exit: true

mqtt:
  enabled: true
  host: 127.0.0.1
  port: 1883

sim:
  scenario: scenarios/walking_person.yaml
  run_vehicle: false           # PX4 SITL is the vehicle
  select_target: true
