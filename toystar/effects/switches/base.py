"""The base of a viscosity switch: what it adds to the viscosity's pair terms and
what state it keeps between steps (toystar/effects/viscosity.py runs it).

A switch is a registered object (the folder, ``switches/__init__.py``) with

* ``pair_terms()``: {stage: (PairTerm, ...)} of the viscosity with the switch (the
  force stage's switched term, and what it sums in the density stage);
* ``alpha_constant(alpha)``: the constant alpha the force term reads;
* for a stateful switch, its state's hooks: ``before_pass`` (its fields into the
  scheme's container P, in the list's cell order), ``after_step`` (the update over a
  step of dt from the last passes), and the outputs and resume hooks
  (``snapshot_fields``, ``summary_entries``, ``restart_data``, ``restore``), as an
  effect's.

A stateless switch (none, Balsara) writes only the first two.
"""


class Switch:
    """Base: no state; the viscosity's term as it is."""

    name = ""
    help = ""
    params: dict = {}  # settings of its own in [effects.viscosity] (the Cullen-Dehnen decay_length)

    def __init__(self, values):
        self.values = values

    @staticmethod
    def provides(values):
        """{field: what it is}: the per-particle quantities the switch keeps (Effect.provides)."""
        return {}

    def pair_terms(self):
        from toystar.physics.sph import VISCOSITY

        return {"force": (VISCOSITY,)}

    def alpha_constant(self, alpha):
        return alpha

    def before_pass(self, stage, state, nl, P):
        """Before a pass with its terms: its fields into P (cell order nl.perm)."""

    def after_step(self, P, perm, dt):
        """After a step of dt (0: the state a run starts from), from the step's last
        passes (P in the cell order perm)."""

    def snapshot_fields(self):
        return {}

    def summary_entries(self):
        return {}

    def restart_data(self, P, perm):
        """Arrays a resumed run needs; P and perm those of the last force pass (None
        before the first)."""
        return {}

    def restore(self, data, state, fields):
        """Take back restart_data() (Effect.restore)."""
