"""The physics of the sheet, free of any loop machinery: kernels, the equation of
state, the pair terms of the SPH sums, the polytrope, and the O(N^2) references.

The kernels' names are here (not in ``kernels.py``, which compiles them) so that a
scene can be read and checked without importing numba.
"""

CUBIC_SPLINE = 0
WENDLAND_C2 = 1
WENDLAND_C4 = 2

KERNELS = {"cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2, "wendland_c4": WENDLAND_C4}
KERNEL_HELP = {
    "cubic_spline": "cubic B-spline, support h (the sheet's kernel)",
    "wendland_c2": "Wendland C2, support h: free of the pairing instability",
    "wendland_c4": "Wendland C4, support h: smoother, more neighbours per particle",
}

# fastmath flags of the compiled SPH loops: reassociation lets LLVM add a particle's
# terms in SIMD lanes (results change at round-off), contraction fuses multiply-adds.
# Never 'nnan', 'ninf' or 'fast': they would let the compiler assume NaN/Inf away, and
# the watchdog must see them.
SIMD_FASTMATH = {"reassoc", "contract", "nsz"}
