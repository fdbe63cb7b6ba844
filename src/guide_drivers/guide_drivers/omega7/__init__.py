"""Omega.7 haptic handle: device interface, simulated twin, Force Dimension backend."""
