"""Stella B2 base: protocol, safety gate, link, motor model, odometry, simulated controller."""
