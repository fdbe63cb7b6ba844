"""The data-collection protocol the robot runs: random guidance and the session recorder."""
