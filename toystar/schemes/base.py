"""The base of every SPH scheme: the object that owns a run's neighbour search, its
particle container, its smoothing lengths and the ordered passes over the list.

A scheme is the SPH formulation as one object (as SWIFT's one-folder-a-scheme
``hydro_*`` interface, or PySPH's ``Scheme.get_equations`` groups). The effects that
act through neighbour sums (the pressure force, the viscosity) do not run loops:
they *contribute* to the scheme

* pair terms for its stages (``Effect.pair_terms``: {stage: (PairTerm, ...)}, the
  stages a scheme names in ``STAGES``), with the constants they read
  (``Effect.pair_constants``), and
* ``Effect.before_pass(stage, state, nl, P)``: the per-particle fields they read,
  made ready in the scheme's container P, in the list nl's cell order.

The scheme composes each stage's terms, its own and the contributed ones, into one
pass (toystar/compile/pair_passes.py), and may give a contributed term the form its
formulation needs (``form``: the grad-h scheme runs eq. (2) with each particle's own
H and the grad-h factors). No effect reaches into another, or into the scheme: what
they share goes through the container the scheme hands them and through
``state.fields``.

In a run the scheme is one of the run's parts beside the effects
(effects/__init__.py ``build_effects``), just before the effect whose table holds its
settings ([effects.pressure]): it keeps the hooks an effect has (effects/base.py),
with the same meaning, so the time loop, the outputs and a resume treat it as they
treat an effect.

A new scheme is a module (or a folder) in this package with a subclass of Scheme,
and a line in the registry, ``toystar/schemes/__init__.py``; a scene chooses it with
``[effects.pressure] scheme = "..."``.
"""


class Scheme:
    """Base: the hooks of a run's part, none doing anything (as effects/base.py's)."""

    name = ""  # the registry's name, as a scene writes it
    summary = ""
    params: dict = {}  # the settings it reads from its table ([effects.pressure])
    STAGES: tuple = ()  # the stages that contributed terms may join, in the step's order
    drag_rate = 0.0
    after_step = None

    def __init__(self, values, star):
        self.values = {**{k: p.default for k, p in self.params.items()}, **values}
        self.star = star

    @staticmethod
    def provides(values):
        """{field: what it is}: the per-particle quantities the scheme computes
        (Effect.provides)."""
        return {}

    def join(self, effects):
        """Take the pair terms the scene's effects contribute (Effect.pair_terms)."""

    def form(self, term):
        """The term this scheme runs for a contributed `term` (itself unless the
        formulation has its own form of it)."""
        return term

    def prepare(self, state):
        """Set up what the scheme keeps in the state before the first step."""

    def accelerate(self, state, a):
        """Run the step's passes and add their accelerations at state.x to a."""

    # the outputs and a resume, as an effect's (effects/base.py)
    def energies(self, state):
        return {}

    def losses(self):
        return {}

    def time_scales(self, state):
        return {}

    def stability_limits(self, integrator, system):
        return {}

    def attributes(self):
        return {}

    def snapshot_fields(self, state):
        return {}

    def summary_entries(self, state):
        return {}

    def time_split(self):
        return {}

    def restart_data(self):
        return {}

    def restore(self, data, state, fields):
        """Take back restart_data() from a snapshot, for the resumed `state`."""
