# A few minutes on one GPU (bf16), same data and augmentation as sim_cpu.yaml:
#   follow train --config configs/train/gpu_short.yaml
# Several GPUs: torchrun --nproc_per_node N -m follow train --config configs/train/gpu_short.yaml
out_dir: runs/train/gpu_short
seed: 20261212
epochs: 8
pairs_per_epoch: 12800
batch_size: 64           # per process
num_workers: 12
device: cuda
precision: auto          # bf16 where the GPU supports it, else fp16 with loss scaling
checkpoint_every_steps: 100
log_every_steps: 10
sources:
  - {type: sim, path: runs/sim_export/train/walking_person, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/runner_occlusion, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/car_road, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/crossing_lookalikes, frame_range: 50}
  - {type: sim, path: runs/sim_export/train/fast_lowres, frame_range: 50}
backbone:
  unfreeze_epoch: 0
  trainable_layers: [layer1, layer2, layer3, layer4, layer5]
optim:
  warmup_epochs: 1
  warmup_lr_start: 0.002
  lr_start: 0.01
  lr_end: 0.0005
  backbone_lr_mult: 1.0
sampler:
  template_photometric:
    {color_std: 0.1, blur_prob: 0.0, brightness: 0.15, contrast: 0.3, saturation: 0.3,
     gray_prob: 0.05, noise_std: 0.02}
  search_photometric:
    {color_std: 0.1, blur_prob: 0.2, blur_max_px: 21, brightness: 0.15, contrast: 0.3,
     saturation: 0.3, gray_prob: 0.05, noise_std: 0.02}
