# A live Intel RealSense (D400 series) at 640x480, 30 fps, depth aligned to colour by the SDK:
# the TUM real-time schedule (a Kinect-class sensor at the same size). `data.playback` plays
# a recording instead of a camera, `--record DIR` keeps the frames as a folder dataset.
inherit_from: tum/realtime.yaml
data:
  kind: realsense
  path: ""
  crop_edge: 0
