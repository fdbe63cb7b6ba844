"""Safety limits of the guide's drivers: the robot's, not the paper's figures."""

MAX_WHEEL_RADPS = 5.0
"""Largest wheel speed the B2 driver sends, rad/s at the wheel (the top of the paper's range)."""
CV_UNIT_MAX = 270
"""Largest magnitude of a CV velocity field (motor-shaft rad/s)."""
OMEGA7_MAX_FORCE_N = 12.0
"""Largest force the Omega.7 handle renders, N (the device's continuous rating)."""
