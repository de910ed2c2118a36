# A fast cyclist (about 8 m/s) wandering, seen at 10 fps and 320x240 with strong sensor effects.
name: fast_lowres
seed: 53
duration_s: 60
camera:
  width_px: 320
  height_px: 240
  hfov_deg: 90
  pitch_down_deg: 40
  fps: 10
  noise_std: 5.0
  exposure_s: 0.025
  jpeg_quality: 55
  exposure_jumps_per_min: 3
world:
  ground: asphalt
  roads:
    - points_ne_m: [[-70, 10], [70, 10]]
      width_m: 10
targets:
  - kind: cyclist
    motion:
      type: random_walk
      start_ne_m: [18, 0]
      speed_m_s: 8.0
      speed_jitter: 0.3
      turn_every_s: 4
      max_turn_deg: 70
      turn_rate_deg_s: 60
      bounds_radius_m: 40
occluders:
  - {kind: tree, centre_ne_m: [30, -10], size_m: [7, 7], height_m: 8}
lighting:
  variation: 0.3
  cloud_events_per_min: 3
wind: {mean_north_m_s: 3.0, mean_east_m_s: -1.0, gust_std_m_s: 1.5, gust_tau_s: 2.0}
vehicle: {takeoff_alt_m: 15}
