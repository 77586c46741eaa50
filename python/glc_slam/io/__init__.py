"""File formats: TUM trajectories and 3DGS PLY."""
