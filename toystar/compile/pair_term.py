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

The declaration is checked against the term's source (``check_declaration``): every
``P.name[...]`` the term, its finish and the compiled functions they hand P to read
must be declared, and every declared array read or summed; a constant likewise. The
pass generator runs the check when it first writes a pass's source
(compile/pair_passes.py), so a run costs nothing for it once the pass is cached.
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


def _reads(func, param):
    """{"arrays": names, "constants": names} of `param`'s fields that the source of
    `func` reads (``P.name[...]`` an array, ``P.name`` alone a constant), and of the
    compiled functions it passes `param` to, followed into their sources."""
    import ast
    import inspect
    import textwrap

    f = getattr(func, "py_func", func)
    tree = ast.parse(textwrap.dedent(inspect.getsource(f)))
    arrays, constants = set(), set()
    subscripted = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Subscript)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == param:
            (arrays if id(node) in subscripted else constants).add(node.attr)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            callee = f.__globals__.get(node.func.id)
            passed = [k for k, a in enumerate(node.args) if isinstance(a, ast.Name) and a.id == param]
            if passed and callee is not None and hasattr(getattr(callee, "py_func", callee), "__code__"):
                inner = getattr(callee, "py_func", callee).__code__.co_varnames[passed[0]]
                more = _reads(callee, inner)
                arrays |= more["arrays"]
                constants |= more["constants"]
    return {"arrays": arrays, "constants": constants}


def check_declaration(term, always_there=()):
    """A ValueError naming the term where its declaration and its source disagree: an
    array or constant the term (its function, its finish and the compiled functions
    they hand P to) reads that it does not declare, or one it declares and neither
    reads nor sums. `always_there`: fields every container has (the list's x, y, z, m,
    inv_h), which a term may read undeclared."""
    try:
        # P is a term's 7th argument (i, j, dx, dy, dz, r, P), a finish's 2nd (i, P)
        read = _reads(term.function, getattr(term.function, "py_func", term.function).__code__.co_varnames[6])
        if term.finish is not None:
            more = _reads(term.finish, getattr(term.finish, "py_func", term.finish).__code__.co_varnames[1])
            read = {k: read[k] | more[k] for k in read}
    except (OSError, TypeError) as exc:  # no source to read: a pass could not import it either
        raise ValueError(f"pair term {term.name}: its source cannot be read ({exc})") from None
    declared = {"arrays": set(term.arrays), "constants": set(term.constants)}
    problems = []
    for kind in ("arrays", "constants"):
        missing = read[kind] - declared[kind] - (set(always_there) if kind == "arrays" else set())
        unused = declared[kind] - read[kind] - (set(term.components()) if kind == "arrays" else set())
        if missing:
            problems.append(f"reads {kind} it does not declare: {', '.join(sorted(missing))}")
        if unused:
            problems.append(f"declares {kind} it neither reads nor sums: {', '.join(sorted(unused))}")
    if problems:
        raise ValueError(f"pair term {term.name}: " + "; ".join(problems) + " (compile/pair_term.py)")
