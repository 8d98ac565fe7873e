"""The base of every effect: what an effect may say of itself and add to a run.

An effect is one small class in a file of its own (``pressure.py``,
``linear_gravity.py``, ``damping.py``), registered in ``toystar/effects/__init__.py``:
its equation and parameters in its docstring and ``params``, and its force law in its
own methods:

* ``accelerate(state, a)`` adds the effect's acceleration at state.x to a (N, 3)
  (the pressure force, a = -lambda x);
* ``drag_rate`` is nu of a linear drag a = -nu v, which the integrators' kicks solve
  exactly (``damping.kick_weights``).

An effect module imports its compiled parts only when the effect is built, so reading
and checking a scene never imports numba.
"""

from toystar.errors import ConfigError

# what Effect.equilibrium gives for a run the effect is in but whose equilibrium it
# does not know (self-gravity with an n that has no surface): the run then has none
NO_KNOWN_EQUILIBRIUM = "no known equilibrium"


def constant_for_star(where, key, formula, star, hint=""):
    """The constant formula(M, R, K, n) of [star] that a parameter = "auto" stands for
    (lambda of the linear gravity, G of self-gravity), or a ConfigError naming `where`
    and `key` when it overflows, divides by zero or is not a positive number."""
    import math

    try:
        value = formula(star["M"], star["R"], star["K"], star["n"])
    except (ArithmeticError, ValueError):
        value = math.inf
    if not 0.0 < value < math.inf:
        raise ConfigError(f'[effects.{where}] {key} = "auto": the polytrope formula gives {value:g} for [star] '
                          f"M = {star['M']:g}, R = {star['R']:g}, K = {star['K']:g}, n = {star['n']:g}"
                          f"{hint}; choose [star] values in range or give {key}")
    return value


class Effect:
    """Base: no acceleration, no drag, no energy, no time scale, nothing in the outputs."""

    name = ""
    """The effect's name in a scene: its table is ``[effects.NAME]``."""
    summary = ""
    """One line on what it is (the parameter reference opens its table with it)."""
    equation = ""
    """Its force law in one line of plain text (the parameter reference shows it)."""
    params: dict = {}
    """{key: Param} of its table: every key it accepts, typed and checked."""

    # The three extension points below are class attributes, not methods, so that an
    # effect without one is told apart without a call: System gathers only the effects
    # whose accelerate / after_step is not None, and sums every drag_rate.
    drag_rate: float = 0.0
    """nu of the effect's linear drag a = -nu v (0: none). The integrators' kicks solve
    the scene's total drag exactly (``damping.kick_weights``) instead of adding it to the
    acceleration; an effect sets it in ``__init__`` (damping: ``nu``)."""

    accelerate = None
    """``accelerate(state, a)``: a method that adds the effect's acceleration at
    ``state.x`` to ``a``, an (N, 3) array that holds the sum of the effects before it
    (the pressure force, a = -lambda x). ``None`` (the default) for an effect that acts
    only through its drag: it is then never called."""

    after_step = None
    """``after_step(state, dt)``: a method that looks at the synchronous state after
    every step of ``dt``, and with ``dt = 0`` at the state a run starts or resumes from
    (the viscosity books its energy loss there). ``None`` (the default) for the effects
    that need not: no call at all."""

    configures_scheme = False
    """Whether this effect's table holds the settings of the run's SPH scheme
    (``toystar.schemes``: ``[effects.pressure]``'s h, kernel, scheme, ...); the scheme is
    then built from them."""

    def __init__(self, values, star):
        # the defaults of the keys a caller left out (a scene's values come complete)
        self.values = {**{k: p.default for k, p in self.params.items()}, **values}

    @staticmethod
    def equilibrium(star, attributes):
        """The analytic equilibrium (a profile of physics.polytrope) in which this effect,
        alone with the pressure, holds [star]: from `attributes`, what the run's effects'
        attributes() gave (or a finished run's outputs saved). None when the run has not
        this effect; NO_KNOWN_EQUILIBRIUM when it has, but no equilibrium is known. The
        linear gravity's is the toy star's, self-gravity's the Lane-Emden star's."""
        return None

    @staticmethod
    def provides(values):
        """{field: what it is} of the per-particle quantities an effect with these
        checked values computes for the others, by the one name the code gives each
        (state.fields, snapshot_fields; the snapshots' names: io/snapshot_layout.py
        DATASET_NAMES): the pressure's density, pressure, sound_speed, ..."""
        return {}

    @staticmethod
    def needs(values):
        """{field: why} of the per-particle quantities an effect with these checked
        values reads, which another effect of the scene must provide (the viscosity
        reads sound_speed; self-gravity's softening = "auto" the smoothing_length). A
        need that no effect of the scene provides is an error when the scene is read."""
        return {}

    def pair_terms(self):
        """{stage: (PairTerm, ...)} this effect adds to the passes over the neighbour
        list ("density": summed with eq. (1); "force": with eq. (2)), which the run's
        scheme (toystar/schemes/) composes into one pass per stage with its own terms
        and the other effects': the pressure's and the viscosity's in the force pass.
        Its declarations (compile/pair_term.py) say what it reads and sums."""
        return {}

    def pair_constants(self):
        """{name: value} of the constants this effect's pair terms read (alpha, beta)."""
        return {}

    def before_pass(self, stage, state, nl, P):
        """Before a pass that runs this effect's terms: ready what they read in the
        list's cell order P (the viscosity gathers the velocities)."""

    def prepare(self, state):
        """Set up what the effect keeps in the state before the first step."""

    def energies(self, state):
        """{name: energy} this effect stores (potential, internal): an open set, summed
        with the kinetic energy into the total."""
        return {}

    def losses(self):
        """{name: energy} this effect has removed from the system so far (viscosity's; a
        drag's loss is the diagnostics plot's integral of 2 nu E_kin): diagnostics
        columns E_lost_<name>, apart from the energies summed into E_total."""
        return {}

    def time_scales(self, state):
        """{description: seconds}: the scales an adaptive step must resolve."""
        return {}

    def stability_limits(self, integrator, system):
        """{description: largest stable dt} of a fixed step with `integrator` (a name)
        under the scene's `system` (its total drag), where one is known up front."""
        return {}

    def attributes(self):
        """{name: scalar} describing the run in its outputs (snapshot Parameters, summary)."""
        return {}

    def snapshot_fields(self, state):
        """{dataset name: (N,) array} for the snapshots' PartType0 group."""
        return {}

    def summary_entries(self, state):
        """{key: value} for summary.json at the end of a run."""
        return {}

    def time_split(self):
        """{what: wall seconds} this effect spent in its passes over the particles so
        far (the run's summary splits the time loop with these)."""
        return {}

    def restart_data(self):
        """Arrays a resumed run needs to continue bit for bit."""
        return {}

    def restore(self, data, state, fields):
        """Take back restart_data() from a snapshot, for the resumed `state`; `fields`
        are the snapshot's particle fields by the code's names (what snapshot_fields() wrote)."""
