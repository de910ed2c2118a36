# A runner passes under a tree (partial occlusion) and a carport roof (full occlusion).
name: runner_occlusion
seed: 23
duration_s: 40
camera:
  pitch_down_deg: 40
  fps: 30
world:
  size_m: 150
  ground: grass
  roads:
    - points_ne_m: [[-60, -1], [140, -1]]
      width_m: 2.5
      lane_markings: false
targets:
  - kind: person
    motion:
      type: waypoints
      points_ne_m: [[15, 0], [40, 0], [70, -1], [110, -1]]
      speed_m_s: 3.5
occluders:
  - {kind: tree, centre_ne_m: [32, 1.8], size_m: [6, 6], height_m: 7}
  - {kind: roof, centre_ne_m: [55, -0.5], size_m: [8, 6], height_m: 3.2}
  - {kind: tree, centre_ne_m: [85, -0.5], size_m: [8, 8], height_m: 9}
  - {kind: building, centre_ne_m: [70, 12], size_m: [12, 8], height_m: 6}
wind: {mean_north_m_s: 0.0, mean_east_m_s: 2.0, gust_std_m_s: 1.0, gust_tau_s: 2.0}
vehicle: {start_north_m: 0, start_east_m: 0, start_yaw_deg: 0, takeoff_alt_m: 12}
