# walking_person on a gimbal, with an operator who changes the stance in flight: from
# 8 m behind at 6 m high to 25 m behind at 25 m high. The camera starts at 30 deg down,
# the app's default fixed mount: a fixed camera keeps the walker centred at one stance
# only, the gimbal keeps it centred through the change.
extends: walking_person_gimbal.yaml
name: stance_change_gimbal
camera: {pitch_down_deg: 30}
operator:
  changes:
    - {after_engage_s: 0, set: {follow_distance_m: 8, follow_height_m: 6}}
    - {after_engage_s: 14, set: {follow_distance_m: 25, follow_height_m: 25}}
