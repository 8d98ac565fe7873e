"""The physics of the sheet, free of any loop machinery (that is toystar/compile/):
kernels, the equation of state, the pair terms of the SPH sums, the polytrope, and
the O(N^2) references.

The kernels' names are here (from the registry in ``smoothing_kernels``, not from
``kernels.py``, which compiles them) so that a scene can be read and checked without
importing numba.
"""

from toystar.physics.smoothing_kernels import REGISTRY as _KERNEL_REGISTRY

# a kernel's id is its place in the registry (physics/smoothing_kernels/__init__.py)
KERNELS = {kernel.name: k for k, kernel in enumerate(_KERNEL_REGISTRY)}
KERNEL_HELP = {kernel.name: kernel.help for kernel in _KERNEL_REGISTRY}
CUBIC_SPLINE = KERNELS["cubic_spline"]  # the sheet's kernel
