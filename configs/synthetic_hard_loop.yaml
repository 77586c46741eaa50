# The hard loop-closure case (issue 15): the synthetic loop at twice the speed (50 frames for
# the turn: more drift per frame) whose revisit of the start comes at the very end from
# another viewpoint (turned 30 degrees, 15 cm higher).
inherit_from: synthetic.yaml
data:
  synthetic_frames: 50
  synthetic_revisit_yaw_deg: 30.0
  synthetic_revisit_height: 0.15
