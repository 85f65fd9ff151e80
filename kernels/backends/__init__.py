"""Kernel backends: NumPy (reference, float64), Warp and Taichi (float32, CPU or CUDA). See ``base.py``."""
