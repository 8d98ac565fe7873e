"""The registry of smoothing kernels: one file each (``kernel.py`` says what a kernel
gives), one line here. A kernel's id, which the compiled loops are specialised on, is
its place in REGISTRY; a scene names it by ``Kernel.name``.
"""

from toystar.physics.smoothing_kernels import cubic_spline, wendland_c2, wendland_c4

REGISTRY = (
    cubic_spline.KERNEL,
    wendland_c2.KERNEL,
    wendland_c4.KERNEL,
)

BY_NAME = {kernel.name: kernel for kernel in REGISTRY}
