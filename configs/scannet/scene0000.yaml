# ScanNet scene0000_00 (colour resized to the 640x480 depth). Gaussian-SLAM's ScanNet values.
inherit_from: ../base.yaml
data:
  kind: scannet
  path: data/scannet/scans/scene0000_00
tracking:
  render:  # with tracking.method: render
    iterations: 200
mapping:
  iterations: 100
  pruning_opacity: 0.5
