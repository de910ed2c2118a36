# The embedded default of `follow run`: the sim vehicle (its own process, like a SITL) and
# the sim camera, the real MAVSDK core talking MAVLink to the sim vehicle over loopback
# UDP, and the shipped SiamAPN checkpoint tracking on the rendered frames.
# `--set tracker.type=oracle` flies the same with the sim's true box instead.
# Relative paths resolve against this file's folder.
version: 1
vehicle_id: sim1

source:
  type: sim                    # render the scenario from the vehicle's telemetry pose

tracker:
  type: siamapn                # weights unset: the shipped checkpoint (docs/model-card.md)
  precision: auto              # bf16 on CPUs with native bf16 (AMX), fp16 on CUDA, else fp32
                               # lost_score unset: the threshold calibrated with the weights
  lost_after_frames: 3         # lost after 3 low frames in a row; low frames never steer

camera:
  from_scenario: true          # intrinsics and mount from the scenario's camera

controller:                    # keep the target near the image centre: for a camera
  follow_distance_m: 12.0        # pitched down by p, choose height ~ distance * tan(p)
  follow_height_m: 9.5

gimbal:                        # point the vehicle's gimbal (docs/gimbal.md); the sim
  enabled: false               #   vehicle carries one in the *_gimbal scenarios:
  mode: pitch                  #   --set gimbal.enabled=true
                               #   --set sim.scenario=configs/scenarios/walking_person_gimbal.yaml

safety:
  max_horizontal_speed_m_s: 6.0
  max_vertical_speed_m_s: 2.0
  max_yaw_rate_deg_s: 60.0
  min_height_m: 3.0
  max_height_m: 40.0
  geofence_radius_m: 300.0
  max_target_distance_m: 40.0
  lost_hold_s: 3.0
  lost_action: none

flight:
  url: udpin://127.0.0.1:14540
  allow_arm: true
  allow_takeoff: true
  takeoff_alt_m: 10.0
  land_on_exit: true

mqtt:
  enabled: false               # --set mqtt.enabled=true to drive it from an operator
  host: 127.0.0.1
  port: 1883

sim:
  scenario: scenarios/walking_person.yaml
  run_vehicle: true
  api_port: 14540
  select_target: true

recorder:                      # every flight is recorded (docs/recording.md);
  enabled: true                #   under <--out>/recordings/ for follow run
  out_dir: ../runs/recordings
