"""What a smoothing kernel is: one object with its name, its two forms and its
constants. A kernel's file (``cubic_spline.py``, ...) makes one ``Kernel``; the
registry (``__init__.py``) lists them. Plain Python, no numba: reading a scene needs
the names; ``toystar.physics.kernels`` compiles the forms.

Every kernel has compact support radius H (W = 0 for r >= H; docs/physics.md §1)
and is normalised to 1 over that support. With q = r/H:

* ``w(r, H)``, ``dw_dr(r, H)``: the textbook (piecewise) W and dW/dr, which the O(N^2)
  references use and against which the fast forms are tested;
* ``shape(q)``, ``shape_dq(q)``: the branch-free W H^3/norm and its d/dq, built from
  (1 - q)+ = max(1 - q, 0) so that they vanish for q >= 1 without an ``if``: a loop
  over a neighbour list that also holds particles beyond H has no unpredictable
  branch and vectorises. W = norm/H^3 shape(q), dW/dr = norm/H^4 shape_dq(q), and
  dW/dH = -norm/H^4 (3 shape(q) + q shape_dq(q));
* ``norm``: the constant above;
* ``gamma``: SWIFT's kernel gamma = H / h (support radius over SWIFT's smoothing
  length h = 2 sigma, sigma^2 the kernel's variance per dimension; Dehnen & Aly 2012),
  which the snapshots write for SWIFT's readers: computed from the kernel itself, so a
  new kernel cannot carry another kernel's constant.
"""

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from math import pi

# Simpson's rule on this many intervals of [0, 1]: q = 1/2, where the cubic spline's
# pieces meet, is a panel boundary; the moment is then exact to about 1e-13
MOMENT_INTERVALS = 2000


@dataclass(frozen=True)
class Kernel:
    name: str
    help: str
    norm: float
    w: Callable
    dw_dr: Callable
    shape: Callable
    shape_dq: Callable

    def dw_dh(self, r, H):
        """dW/dH (r, H) = -norm/H^4 (3 shape(q) + q shape_dq(q)), q = r/H (plain Python)."""
        q = r / H
        return -self.norm / H ** 4 * (3.0 * self.shape(q) + q * self.shape_dq(q))

    @cached_property
    def gamma(self):
        """H / (2 sigma) with sigma^2 = (1/3) int r^2 W d^3r = (4 pi/3) norm int_0^1 q^4 shape(q) dq
        (H = 1), to SWIFT's six decimals (kernel_hydro.h: 1.825742 for the cubic spline)."""
        n = MOMENT_INTERVALS
        total = 0.0
        for k in range(n + 1):
            q = k / n
            total += (1 if k in (0, n) else 4 if k % 2 else 2) * q ** 4 * self.shape(q)
        variance = 4.0 * pi / 3.0 * self.norm * total / (3 * n)
        return round(1.0 / (2.0 * variance ** 0.5), 6)
