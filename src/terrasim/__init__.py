"""terrasim: wheels on deformable soil.

Muro's analytic rigid wheel (``terrasim.analytic``), the two-axle vehicle on a slope (``terrasim.vehicle``), grid
kernels in Warp and Taichi (``terrasim.kernels``), scene files (``terrasim.scenes``). Importing this package imports
neither Warp nor Taichi; the kernel backends load them when first asked for.
"""

__version__ = "0.1.0"
