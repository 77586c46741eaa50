"""Loop closure: place recognition (NetVLAD over a pretrained CNN), keyframe databases, and
map adjustment after pose-graph optimisation (the paper's section IV-C)."""
