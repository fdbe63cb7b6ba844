"""Simulated blindfolded participants, data collection to rosbag2, dataset reader."""
