"""Xtion depth camera: device interface, simulated twin, its renderer, OpenNI2 backend, codecs."""
