# People dressed alike cross the target's path: one beside it, one between it and a
# camera that follows from behind (about t = 11.5 s); a third wanders nearby.
name: crossing_lookalikes
seed: 41
duration_s: 40
camera:
  pitch_down_deg: 35
  fps: 30
world:
  ground: sand
lighting:
  sun_elevation_deg: 35
targets:
  - kind: person
    colour_bgr: [40, 40, 200]
    motion:
      type: waypoints
      points_ne_m: [[18, -15], [18, 0], [18, 25]]
      speed_m_s: 1.3
distractors:
  - kind: person
    look_like: 0
    look_variation: 0.05
    motion:
      type: waypoints
      points_ne_m: [[20, 15], [19, 0], [17, -25]]
      speed_m_s: 1.4
  - kind: person
    look_like: 0
    look_variation: 0.05
    motion:
      type: waypoints
      points_ne_m: [[26, -1.2], [10, -1.2]]
      speed_m_s: 1.4
      start_delay_s: 5.65
  - kind: person
    look_like: 0
    look_variation: 0.2
    motion:
      type: random_walk
      start_ne_m: [24, -5]
      speed_m_s: 1.0
      turn_every_s: 4
      bounds_radius_m: 8
vehicle: {takeoff_alt_m: 10}
