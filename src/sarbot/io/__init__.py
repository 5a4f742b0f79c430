"""ROS 2 interoperability: message conversion, rosbag2 (MCAP) recording and reading, live Foxglove view."""
