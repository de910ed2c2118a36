# Phase 2 of configs/train/mobile_cpu.yaml: from its epoch 14 (the best one-pass AUC on
# ../shared/data/sot-val), the last two backbone blocks (features.7, features.8) train
# too, at a tenth of the heads' learning rate, for 4 epochs; kept only where the
# validation (sot-val one-pass and the crop validation) says it helps. Its first epoch gave
# 0.669 on sot-val against 0.667 for its start, so it was not continued (docs/model-card.md).
#   nice -n 19 follow train --config configs/train/mobile_cpu_phase2.yaml --no-progress
out_dir: runs/train/mobile_cpu_phase2
seed: 20261223
epochs: 4
pairs_per_epoch: 8000
batch_size: 32
num_workers: 1
device: cpu
precision: fp32
threads: 2
checkpoint_every_steps: 25
log_every_steps: 5
export_fp16: true
validation:
  path: ../shared/data/train-sot
  sequences: [uav123_10fps_group3_2, uav123_10fps_wakeboard4, uav123_10fps_building5,
              uavdt_S1001, otb_Crossing, vot_ball1]
# Real : sim = 3 : 1 of the pairs. frame_range counts stored crops (every 3rd frame).
sources:
  - type: crop511
    path: ../shared/data/train-sot
    weight: 3.0
    frame_range: 30
    exclude: [uav123_10fps_group3_2, uav123_10fps_wakeboard4, uav123_10fps_building5,
              uavdt_S1001, otb_Crossing, vot_ball1]
  - {type: sim, path: runs/sim_export/train/walking_person, weight: 0.2, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/runner_occlusion, weight: 0.2, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/car_road, weight: 0.2, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/crossing_lookalikes, weight: 0.2, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/fast_lowres, weight: 0.2, frame_range: 50}
model:
  weights: runs/train/mobile_cpu/weights_epoch_014.pt
  architecture: {backbone: nanotrack_v2, apn_channels: 64, head_channels: 64, shallow_block: 6}
backbone:
  unfreeze_epoch: 0
  trainable_layers: [features.7, features.8]
optim:
  momentum: 0.9
  weight_decay: 1.0e-4
  warmup_epochs: 0
  lr_start: 0.002
  lr_end: 0.0005
  backbone_lr_mult: 0.1
  grad_clip_norm: 10.0
  max_loss: 10000.0
loss: {cls1: 1.2, cls2: 1.0, cls3: 1.0, loc_l1: 1.0, loc_iou: 1.0, cls: 1.0, loc: 1.0, shape: 1.0}
# Negative pairs (template and search from different sequences) one time in five, labelled
# as negatives everywhere, so that the score falls when the search holds no target.
labels:
  negative_labels: linked
  loc_pos_iou: 0.6          # the official 0.72 leaves the stride-16 regression few anchors
  loc_max_pos: 32
sampler:
  exemplar_size_px: 127
  search_size_px: 255
  context_amount: 0.5
  template_shift_px: 4.0
  template_scale: 0.05
  search_shift_px: 64.0
  search_scale: 0.18
  negative_prob: 0.2
  flip_prob: 0.5
  region_prob: 0.5
  region_scale: [0.5, 2.0]
  template_photometric:
    {color_std: 0.1, blur_prob: 0.0, brightness: 0.1, contrast: 0.2, saturation: 0.2,
     gray_prob: 0.05, noise_std: 0.0}
  search_photometric:
    {color_std: 0.1, blur_prob: 0.2, blur_max_px: 21, brightness: 0.1, contrast: 0.2,
     saturation: 0.2, gray_prob: 0.05, noise_std: 0.01}
teacher:
  type: nanotrack_v2_head
  weights: ../shared/models/nanotrack/v2/nanotrackv2.pth
  weight: 2.0
