# A person walking a loop with turns over mixed ground; a boat on a pond nearby.
name: walking_person
seed: 11
duration_s: 90
camera:
  width_px: 640
  height_px: 480
  hfov_deg: 80
  pitch_down_deg: 35
  fps: 30
  noise_std: 2.0
  exposure_s: 0.01
world:
  size_m: 150
  texel_m: 0.075
  ground: mixed
  roads:
    - points_ne_m: [[-70, -12], [0, -12], [40, -20], [75, -20]]
      width_m: 6
  water:
    - polygon_ne_m: [[45, 30], [60, 28], [70, 40], [62, 55], [48, 52], [40, 42]]
lighting:
  variation: 0.15
  cloud_events_per_min: 1.0
  sun_azimuth_deg: 140
  sun_elevation_deg: 50
targets:
  - kind: person
    motion:
      type: waypoints
      points_ne_m: [[15, 0], [35, 2], [40, 18], [28, 26], [12, 18], [15, 0]]
      speed_m_s: 1.4
      loop: true
  - kind: boat
    motion:
      type: waypoints
      points_ne_m: [[50, 35], [62, 38], [58, 48], [50, 45]]
      speed_m_s: 1.5
      loop: true
occluders:  # scenery, kept clear of the walker's path and the follower's line of sight
  - {kind: tree, centre_ne_m: [62, -14], size_m: [6, 6], height_m: 8}
  - {kind: tree, centre_ne_m: [-14, 42], size_m: [5, 5], height_m: 7}
wind: {mean_north_m_s: 1.0, mean_east_m_s: 0.5, gust_std_m_s: 0.5, gust_tau_s: 2.0}
vehicle: {start_north_m: 0, start_east_m: 0, start_yaw_deg: 0, takeoff_alt_m: 10}
