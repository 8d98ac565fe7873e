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
  length, Dehnen & Aly 2012), which the snapshots write for SWIFT's readers.
"""

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Kernel:
    name: str
    help: str
    norm: float
    gamma: float
    w: Callable
    dw_dr: Callable
    shape: Callable
    shape_dq: Callable

    def dw_dh(self, r, H):
        """dW/dH (r, H) = -norm/H^4 (3 shape(q) + q shape_dq(q)), q = r/H (plain Python)."""
        q = r / H
        return -self.norm / H ** 4 * (3.0 * self.shape(q) + q * self.shape_dq(q))
