# PX4 SITL in Gazebo with a real video stream: the camera's H.264 RTP stream on UDP 5600
# is read through OpenCV and tracked with SiamAPN. OpenCV's FFmpeg backend needs an SDP
# file for raw RTP; a GStreamer-enabled OpenCV can open the pipeline below instead:
#   uri: "udpsrc port=5600 caps=application/x-rtp,media=video,encoding-name=H264,payload=96
#         ! rtph264depay ! h264parse ! avdec_h264 ! videoconvert ! appsink drop=1 sync=false"
#   backend: gstreamer
# Relative paths resolve against this file's folder.
version: 1
vehicle_id: px4gz

source:
  type: opencv
  uri: gazebo-camera.sdp       # an SDP describing RTP/H264 on 127.0.0.1:5600
  backend: ffmpeg
  stall_timeout_s: 1.0

tracker:
  # The shipped checkpoint: SiamAPN on NanoTrack v2's backbone, its heads trained on real
  # aerial crops (research use only, docs/model-card.md); or give your own weights here.
  type: siamapn
  # weights: PATH             # unset: the shipped weights/siamapn-mobile.pt
  device: cpu
  precision: auto
  # lost_score: unset: the threshold calibrated with the weights (docs/model-card.md)
  lost_after_frames: 3

camera:                        # match the Gazebo camera model's sensor
  width_px: 1280
  height_px: 720
  hfov_deg: 90.0
  pitch_down_deg: 30.0
  stabilised: true

controller:                    # keep the target near the image centre: for a camera
  follow_distance_m: 12.0        # pitched down by p, choose height ~ distance * tan(p)
  follow_height_m: 8.0

safety:
  max_horizontal_speed_m_s: 4.0
  max_vertical_speed_m_s: 1.5
  max_yaw_rate_deg_s: 45.0
  min_height_m: 3.0
  max_height_m: 40.0
  geofence_radius_m: 200.0
  max_target_distance_m: 40.0
  lost_hold_s: 3.0

flight:
  url: udpin://127.0.0.1:14540
  connect_timeout_s: 20.0
  health_timeout_s: 60.0
  allow_arm: true
  allow_takeoff: true
  takeoff_alt_m: 10.0
  land_on_exit: true

mqtt:
  enabled: true
  host: 127.0.0.1
  port: 1883
