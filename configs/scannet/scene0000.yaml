# ScanNet scene0000_00 (colour resized to the 640x480 depth). Gaussian-SLAM's ScanNet values.
inherit_from: ../base.yaml
data:
  kind: scannet
  path: data/scannet/scans/scene0000_00
  crop_edge: 0
tracking:
  iterations: 200
  color_weight: 0.6
  rotation_lr: 0.002
  translation_lr: 0.01
mapping:
  iterations: 100
  first_iterations: 100
  pruning_opacity: 0.5
