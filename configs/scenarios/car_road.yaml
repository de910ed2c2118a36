# A car drives a road loop at 10-15 m/s (stopping now and then), under a bridge, past trees.
name: car_road
seed: 37
duration_s: 60
camera:
  hfov_deg: 75
  pitch_down_deg: 35
  fps: 30
  exposure_s: 0.006
world:
  size_m: 300
  texel_m: 0.1
  ground: field
  roads:
    - points_ne_m: [[20, 0], [120, 0], [130, 10], [130, 70], [120, 80], [-40, 80], [-50, 70],
                    [-50, 10], [-40, 0], [20, 0]]
      width_m: 8
lighting:
  variation: 0.2
  cloud_events_per_min: 2.0
targets:
  - kind: car
    motion:
      type: stop_and_go
      points_ne_m: [[20, -2], [120, -2], [128, 10], [128, 70], [120, 78], [-40, 78], [-48, 70],
                    [-48, 10], [-40, -2], [20, -2]]
      speed_m_s: 12.5
      loop: true
      go_s: 20
      stop_s: 2
      jitter: 0.4
      accel_m_s2: 3.0
distractors:
  - kind: car
    look_like: null
    motion:
      type: waypoints
      points_ne_m: [[-40, 82], [120, 82], [132, 70], [132, 10], [120, 2], [-40, 2], [-52, 10],
                    [-52, 70], [-40, 82]]
      speed_m_s: 11
      loop: true
occluders:
  - {kind: bridge, centre_ne_m: [130, 40], size_m: [30, 10], height_m: 6, yaw_deg: 0}
  - {kind: tree, centre_ne_m: [60, 6], size_m: [7, 7], height_m: 9}
  - {kind: tree, centre_ne_m: [75, -7], size_m: [6, 6], height_m: 8}
wind: {mean_north_m_s: 2.0, mean_east_m_s: 0.0, gust_std_m_s: 1.0, gust_tau_s: 3.0}
vehicle: {start_north_m: 0, start_east_m: -5, start_yaw_deg: 0, takeoff_alt_m: 20}
