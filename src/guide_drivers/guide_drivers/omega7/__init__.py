"""Omega.7 haptic handle: the spring, device interface, simulated twin, Force Dimension backend."""
