# Provenance stamped into weights/siamapn-mobile.pt (metadata["card"]) by
#   follow export weights --weights runs/train/mobile_cpu/weights_epoch_014.pt \
#       --out weights/siamapn-mobile.pt --card configs/model_card/siamapn-mobile.yaml \
#       --inference lr=0.02 --inference window_influence=0.65 --inference penalty_k=0.15 \
#       --inference lost_score_threshold=0.0
# docs/model-card.md is the human-readable card.
name: siamapn-mobile
architecture: SiamAPN (anchor proposal network, fusion, three classification branches, regression) on NanoTrack v2's MobileNetV3-style backbone
backbone:
  source: NanoTrack v2 (nanotrackv2.pth, backbone.* tensors, loaded strictly)
  upstream: https://github.com/HonglinChu/SiamTrackers (NanoTrack)
  licence: Apache-2.0
  trained: frozen (features computed without a graph)
training_data:
  - name: train-sot
    what: 33 real aerial and ground sequences as 511x511 crops (the six validation sequences excluded)
    licence: research use only (the licences of its source benchmarks; see its SOURCES.md)
  - name: siamfollow sim export
    what: follow sim export-dataset --randomise, seed 1, 10 x 100 frames per scenario, five scenarios
    licence: same as siamfollow (generated)
selection: one-pass AUC on sot-val and crop validation on the validation split; sot (test) never used
compute: 2-core AMD EPYC (AVX2 only), CPU fp32, nice 19, 3,750 steps of 32 pairs (120,000 pairs), about 1.7 h of training steps
training_config: configs/train/mobile_cpu.yaml (epoch 14 of 20 run)
weights_licence: Apache-2.0 for the backbone tensors; the trained heads carry train-sot's research-use-only terms
