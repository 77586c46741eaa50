# ScanNet at real-time speed: scene0000.yaml with the light schedule that made TUM real time
# (10 mapping iterations per keyframe, 5000 seeding candidates, every submap refined at the
# end). Not measured here: no ScanNet sequence is available to this project's machines.
inherit_from: scene0000.yaml
mapping:
  iterations: 10
  first_iterations: 40
  final_iterations: 200
seeding:
  first_points: 20000
  points_per_keyframe: 5000
