"""Xtion depth camera: device interface, simulated twin, OpenNI2 backend, depth codecs."""
