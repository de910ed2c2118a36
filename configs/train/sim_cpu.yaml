# SiamAPN from scratch on the synthetic world, sized for a 2-core CPU in the background.
# Two exports per scenario S (10 and 30 sequences of 100 frames; see docs/training.md):
#   follow sim export-dataset --scenario S --sequences 10 --frames 100 --seed 1 --randomise \
#       --out runs/sim_export/train/S
#   follow sim export-dataset --scenario S --sequences 30 --frames 100 --seed 2 --randomise \
#       --out runs/sim_export/train2/S
#   follow train --config configs/train/sim_cpu.yaml            (add --resume to continue)
# Paths are relative to the working directory (run from the repository root).
out_dir: runs/train/sim_cpu
seed: 20261212
epochs: 20
pairs_per_epoch: 4000
batch_size: 8
num_workers: 1
device: cpu
precision: auto          # bf16 autocast on CPUs with AMX, else fp32
threads: 2
checkpoint_every_steps: 50
log_every_steps: 5
export_fp16: true
# Seeds 1 and 2 train; held-out evaluation uses seed 9001 (never trained on). A source's
# weight is its share of the pairs: 3.0 for the 30-sequence exports, so every sequence is
# drawn equally often.
sources:
  - {type: sim, path: runs/sim_export/train/walking_person, weight: 1.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/runner_occlusion, weight: 1.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/car_road, weight: 1.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/crossing_lookalikes, weight: 1.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/fast_lowres, weight: 1.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train2/walking_person, weight: 3.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train2/runner_occlusion, weight: 3.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train2/car_road, weight: 3.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train2/crossing_lookalikes, weight: 3.0, frame_range: 50}
  - {type: sim, path: runs/sim_export/train2/fast_lowres, weight: 3.0, frame_range: 50}
model:
  weights: null
  pretrained_backbone: null
backbone:
  # No pretrained backbone is available offline: every layer trains from the start.
  unfreeze_epoch: 0
  trainable_layers: [layer1, layer2, layer3, layer4, layer5]
optim:
  momentum: 0.9
  weight_decay: 1.0e-4
  warmup_epochs: 2
  warmup_lr_start: 0.001
  lr_start: 0.005
  lr_end: 0.0005
  backbone_lr_mult: 1.0  # a random-init backbone learns at the head rate
  grad_clip_norm: 10.0
  max_loss: 10000.0
loss: {cls1: 1.2, cls2: 1.0, cls3: 1.0, loc_l1: 1.0, loc_iou: 1.0, cls: 1.0, loc: 1.0, shape: 1.0}
sampler:
  exemplar_size_px: 127
  search_size_px: 287
  context_amount: 0.5
  template_shift_px: 4.0
  template_scale: 0.05
  search_shift_px: 64.0
  search_scale: 0.18
  negative_prob: 0.05
  # Domain randomisation on top of the official colour offset and blur.
  template_photometric:
    {color_std: 0.1, blur_prob: 0.0, brightness: 0.15, contrast: 0.3, saturation: 0.3,
     gray_prob: 0.05, noise_std: 0.02}
  search_photometric:
    {color_std: 0.1, blur_prob: 0.2, blur_max_px: 21, brightness: 0.15, contrast: 0.3,
     saturation: 0.3, gray_prob: 0.05, noise_std: 0.02}
