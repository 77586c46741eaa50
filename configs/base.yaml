# What every dataset config inherits: nothing beyond the defaults. The defaults and their
# reasons are the dataclass fields of python/glc_slam/config.py (the GLC-SLAM paper's values
# where it gives them: k = 5 keyframes per mapping iteration, lambda = 0.2 in the colour loss,
# alpha_thre 0.6; Gaussian-SLAM's otherwise: submap thresholds 0.5 m / 50 deg, tracking
# weights, learning rates). A config holds only what it changes, with the reason; radii and
# thresholds are in metres and degrees, never squared.
{}
