"""What a pair term declares: the declaration the pair passes are composed from
(toystar/compile/pair_passes.py), as PySPH's ``Equation.loop`` names its arrays.

A pair term is one compiled function of a particle i and a neighbour j,
``term(i, j, dx, dy, dz, r, P)`` with (dx, dy, dz) = x_i - x_j and r = |x_i - x_j|
(physics/sph.py), and this declaration of it:

* ``sums``: what it accumulates over i's row, each a field of the particles: a name
  (a scalar sum, rho_i) or a tuple of three (a vector sum, (ax, ay, az)). The term
  returns its contributions to them, one number per component, in this order (one
  number alone for a single scalar sum). Terms of one pass that name the same sum add
  into one accumulator (the viscosity adds to the pressure's acceleration);
* ``arrays``: the per-particle fields (N,) it reads or writes, its sums included;
* ``constants``: the scalars it reads (the kernel's id, K, alpha, ...);
* ``self_pair``: whether j = i counts (eq. 1's density; an antisymmetric term is 0
  there and leaves it out);
* ``finish``: ``finish(i, P)``, run after the row's sums are stored (the EOS after the
  density).

The particles' container is made from the declarations of a scene's terms: the
neighbour list's x, y, z, m, inv_h, then every array and constant a term names, so a
new term that needs a new quantity declares it here and touches no other file.
"""

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class PairTerm:
    function: Callable
    sums: tuple
    arrays: tuple = ()
    constants: tuple = ()
    self_pair: bool = False
    finish: Callable = None

    @property
    def name(self):
        return self.function.__name__

    def components(self):
        """The sums' components in order: one field name each."""
        return [c for s in self.sums for c in ((s,) if isinstance(s, str) else s)]
