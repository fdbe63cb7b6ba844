"""Drivers of the guide robot: Stella B2 wheels, Omega.7 spring, Xtion depth."""
