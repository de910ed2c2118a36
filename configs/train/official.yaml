# The official recipe for users who hold the datasets and an ImageNet AlexNet-BN backbone:
# 50 epochs of 600,000 pairs, batch 124 over two GPUs, backbone frozen for 10 epochs then
# layers 3-5 at 0.1x the rate, the effective learning-rate table of the official code.
#   torchrun --nproc_per_node 2 -m follow train --config configs/train/official.yaml
# (ImageNet VID and YouTube-BB have no reader here; GOT-10k, LaSOT, COCO and the sim do.)
out_dir: runs/train/official
seed: 123456
epochs: 50
pairs_per_epoch: 600000
batch_size: 62           # per process: 124 over two GPUs
num_workers: 8
device: cuda
precision: auto
checkpoint_every_steps: 1000
log_every_steps: 20
sources:
  - {type: got10k, path: data/GOT-10k/train, weight: 1.0, frame_range: 50}
  - {type: lasot, path: data/LaSOT, weight: 1.0, frame_range: 100}
  - {type: coco, path: data/coco/annotations/instances_train2017.json,
     image_dir: data/coco/train2017, weight: 1.0, frame_range: 1}
  - {type: sim, path: runs/sim_export/train/walking_person, weight: 0.5, frame_range: 50}
model:
  pretrained_backbone: pretrained_models/alexnet-bn.pth
backbone:
  unfreeze_epoch: 10
  trainable_layers: [layer3, layer4, layer5]
optim:
  warmup_epochs: 5
  warmup_lr_start: 0.0025
  lr_start: 0.005
  lr_end: 0.00025
  backbone_lr_mult: 0.1
