"""Backend-neutral physics: factories ``make_*(ops)`` whose functions are compiled for NumPy, Warp and Taichi.

Nothing here imports warp or taichi: every function calls math through the injected ``ops`` namespace
(``terrasim.kernels.backends.base``), is written branch-free (``ops.where``) with one return, and so runs elementwise on
NumPy arrays and per thread in a kernel. Work most cells skip sits behind ``ops.branches`` (see the contract).
"""
