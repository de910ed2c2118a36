# ArduCopter SITL flown visually (docs/ardupilot-sitl.md): MAVSDK listens where the SITL's
# MAVLink output goes (UDP 14550: `sim_vehicle.py -v ArduCopter --out udp:127.0.0.1:14550`,
# or `--set flight.url=tcpout://127.0.0.1:5760` without MAVProxy), and the sim camera renders
# the scenario from the SITL's own telemetry pose, so the oracle tracker can stand in for a
# real camera. The app finds the autopilot from the heartbeat: no flag says which it is.
# Following is GUIDED (MAVSDK's offboard), hold is BRAKE, and a pilot's takeover is any mode
# change out of GUIDED. Set on the SITL first: GUID_TIMEOUT 1 (a lost companion's last
# velocity is zeroed after 1 s instead of 3 s).
# Relative paths resolve against this file's folder.
version: 1
vehicle_id: arducopter-sitl

source:
  type: sim

tracker:                       # SiamAPN on the sim camera's frames, as in configs/sim.yaml
  type: siamapn                #   (--set tracker.type=oracle: the sim's true box instead)
  precision: auto
  lost_after_frames: 3

camera:
  from_scenario: true

controller:
  follow_distance_m: 12.0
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
  url: udpin://127.0.0.1:14550
  connect_timeout_s: 20.0
  health_timeout_s: 90.0       # an ArduCopter SITL's EKF takes ~30 s to use GPS
  allow_arm: true              # a SITL: arming and take-off allowed
  allow_takeoff: true
  takeoff_alt_m: 10.0
  land_on_exit: true

mqtt:
  enabled: true
  host: 127.0.0.1
  port: 1883

sim:
  scenario: scenarios/walking_person.yaml
  run_vehicle: false           # the ArduCopter SITL is the vehicle
  select_target: true
