"""2D LiDAR graph SLAM: log-odds occupancy mapping, correlative scan matching, a GTSAM pose graph with loop
closures, and an offline runner for Carmen logs."""
