"""The application: runs of whole sequences, run folders, reports, the glc-slam CLI and
the viewer. Drives glc_slam.slam.System."""
