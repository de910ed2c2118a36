# walking_person with the camera on a stabilised pitch-yaw gimbal that the autopilot
# manages (Gimbal Protocol v2). Fly it with `--set gimbal.enabled=true` for the app to
# point the gimbal (docs/gimbal.md); without, the gimbal stays where it starts, at the
# camera's pitch, and the flight is walking_person's.
extends: walking_person.yaml
name: walking_person_gimbal
gimbal: {}
