"""Depth VAE and human path prediction network (HPPN): training and inference."""
