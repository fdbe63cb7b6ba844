"""Stella B2 base: serial protocol, safety gate and the link that talks to the controller."""
