"""The SLAM pipeline: System, the map it owns (SlamMap), tracking, keyframes, mapping,
uncertainty and loop closure. Uses the ops; knows nothing of run folders or the CLI."""
