# runner_occlusion with the camera on a stabilised pitch-yaw gimbal that the autopilot
# manages (see walking_person_gimbal.yaml).
extends: runner_occlusion.yaml
name: runner_occlusion_gimbal
gimbal: {}
