"""The physics of the sheet, free of any loop machinery: kernels, the equation of
state, the pair terms of the SPH sums, the polytrope, and the O(N^2) references.

The kernels' names are here (from the registry in ``smoothing_kernels``, not from
``kernels.py``, which compiles them) so that a scene can be read and checked without
importing numba.
"""

from toystar.physics.smoothing_kernels import REGISTRY as _KERNEL_REGISTRY

# a kernel's id is its place in the registry (physics/smoothing_kernels/__init__.py)
KERNELS = {kernel.name: k for k, kernel in enumerate(_KERNEL_REGISTRY)}
KERNEL_HELP = {kernel.name: kernel.help for kernel in _KERNEL_REGISTRY}
CUBIC_SPLINE = KERNELS["cubic_spline"]  # the sheet's kernel

# fastmath flags of the compiled SPH loops: reassociation lets LLVM add a particle's
# terms in SIMD lanes (results change at round-off), contraction fuses multiply-adds.
# Never 'nnan', 'ninf' or 'fast': they would let the compiler assume NaN/Inf away, and
# the watchdog must see them.
SIMD_FASTMATH = {"reassoc", "contract", "nsz"}
