"""The grad-h SPH scheme (toystar's standard): the sheet's density sum and a
smoothing length per particle, fixed or adaptive (Springel & Hernquist 2002), on a
Verlet list.

Its passes, in the order a step runs them (``accelerate``), as SWIFT's hydro scheme
names its parts:

1. **the neighbour list** (``_update_list``): the Verlet list checked against the
   particles' moves and H's growth, built again when it no longer covers every pair
   (toystar/neighbours/verlet.py); x, 1/H and m copied into its cell order, the
   container ``P`` (SWIFT's ``hydro_init_part``).
2. **the smoothing lengths** (adaptive h only, ``_solve_adaptive``): H_i, rho_i and
   Omega_i solved together over the list, H_i = eta (m_i/rho_i)^(1/3), and the EOS
   p_i, c_i, p_i/(Omega_i rho_i^2) (toystar/neighbours/smoothing.py); the list
   rebuilt for the particles whose H outgrew it (``hydro_end_density``).
3. **the density stage**: one pass over the list with eq. (1) and the EOS (fixed h;
   the adaptive solve has summed them) and the density terms the effects contribute
   (the viscosity switches' velocity derivatives) (``runner_iact_density``).
4. **the force stage**: one pass with the pressure effect's eq. (2), in this scheme's
   form (``form``: H_ij = (H_i + H_j)/2 mean; one H for all, fixed h; each particle's
   own H and the grad-h factors, adaptive), and the force terms the effects
   contribute (the viscosity) (``runner_iact_force``).
5. **back from cell order**: rho, p, c and the summed accelerations into the
   particles' order (toystar/neighbours/loops.py).

Before each stage every effect with terms in it readies what they read in P
(``Effect.before_pass``). With ``neighbours = "all_pairs"`` the O(N^2) references
(toystar/physics/reference.py) replace 1-5; they run the pressure force only.

Its settings are [effects.pressure]'s h, eta, kernel, neighbours and skin (the scene
format of before the schemes): ``params`` here.
"""

from time import perf_counter

import numpy as np

from toystar.errors import ConfigError
from toystar.physics import KERNEL_HELP, KERNELS
from toystar.schema import Param, one_of, positive
from toystar.schemes.base import Scheme


def _skin_range(v):
    # a list of radius 11 H holds every pair of any star one would run; beyond, the cell
    # arithmetic overflows (skin = 1e300 was an OverflowError inside the first step)
    return None if 0 <= v <= 10 else f"must be in [0, 10], got {v}"

# rounds of "solve, rebuild the list for the H that outgrew it" before a step gives up
MOST_REBUILD_ROUNDS = 40
# the largest eta: 4 pi/3 eta^3 = 2145 neighbours (list memory grows as eta^3)
LARGEST_ETA = 8.0


def smoothing_length(v):
    return None if v == "adaptive" else positive(v)


def eta_range(v):
    return None if 0.0 < v <= LARGEST_ETA else f"must be in (0, {LARGEST_ETA:g}], got {v}"


class GradhSPH(Scheme):
    """Grad-h SPH on a Verlet list (the module docstring): density (eq. 1) with a
    fixed or an adaptive H_i, the EOS, and the stages the effects' terms join."""

    name = "gradh"
    summary = "grad-h SPH: the sheet's eq. (1) and (2), fixed or adaptive H (Springel & Hernquist 2002)"
    params = {
        "h": Param(("float", "adaptive"), 0.2, "smoothing length: the kernel's support radius H, or \"adaptive\": "
                   "H_i = eta (m_i/rho_i)^(1/3), solved with rho_i every step (grad-h SPH)", smoothing_length),
        "eta": Param("float", 2.2, "with h = \"adaptive\": H_i = eta (m_i/rho_i)^(1/3), about 4 pi/3 eta^3 "
                     "neighbours (2.2: 45, as the sheet's h = 0.2 at the relaxed star's centre)", eta_range),
        "kernel": Param("str", "cubic_spline", "kernel: " + "; ".join(
            f"{k} ({v})" for k, v in KERNEL_HELP.items()), one_of(*KERNELS)),
        "neighbours": Param("str", "verlet", "neighbour search: 'verlet' (cell list + "
                            "Verlet list, O(N)) or 'all_pairs' (the O(N^2) reference)",
                            one_of("verlet", "all_pairs")),
        "skin": Param(("float", "auto"), "auto", "Verlet-list skin as a fraction of h, or \"auto\": "
                      "chosen at each rebuild from how fast the particles move", _skin_range),
    }
    STAGES = ("density", "force")

    def __init__(self, values, star):
        super().__init__(values, star)
        values = self.values
        # the compiled parts, imported only when a scene with pressure runs
        from toystar.compile import pair_passes
        from toystar.neighbours import loops
        from toystar.neighbours.smoothing import TOLERANCE
        from toystar.neighbours.verlet import VerletList
        from toystar.physics import reference, sph

        self._loops, self._passes, self._sph, self._reference = loops, pair_passes, sph, reference
        self.h = values["h"]
        self.adaptive = self.h == "adaptive"
        self.eta = values["eta"]
        self.tolerance = TOLERANCE  # relative, of the adaptive H (a test tightens it)
        self._h_before = None  # the H solved at the step before (adaptive)
        self._same_state = False  # the next solve is at the state its H was solved for (resume)
        self._saved_solution = None  # (rho, Omega) of that state, from its snapshot
        self.kernel = KERNELS[values["kernel"]]
        if self.adaptive:
            from toystar.physics.kernels import KERNEL_NORM

            # below this the particle's own term alone exceeds m eta^3/H^3 at every H: no solution
            least = KERNEL_NORM[self.kernel] ** (1.0 / 3.0)
            if self.eta <= least:
                raise ConfigError(f"[effects.pressure] eta = {self.eta:g} must exceed {least:.4g} with the "
                                  f"{values['kernel']} kernel (a particle's own weight would exceed the density "
                                  f"eta^3 m/H^3 at every H)")
        self.K = star["K"]
        self.gamma = 1.0 + 1.0 / star["n"]
        # eq. (2) in this scheme's forms: (H of the list's particles unequal, all equal);
        # with adaptive H each particle's own H and the grad-h factors either way
        own = ((sph.PRESSURE_FORCE_GRAD_H,) * 2 if self.adaptive
               else (sph.PRESSURE_FORCE, sph.PRESSURE_FORCE_EQUAL_H))
        self._forms = {id(sph.PRESSURE_FORCE): own}
        # with a fixed h the list need not watch the smoothing lengths change
        self.verlet = (VerletList(values["skin"], fixed_h=not self.adaptive) if values["neighbours"] == "verlet"
                       else None)
        self.rho = self.p = self.c = None
        # {stage: [(effect, its pair terms)]} that the scene's effects contribute (join)
        self._joined = {}
        self._stage_passes = {}
        self.pair_evaluations = 0  # (i, j) terms visited, density and force passes together
        # wall seconds in the neighbour search (a Verlet list only), eq. (1) with the EOS, and
        # eq. (2)
        self.seconds = dict.fromkeys((["neighbour lists"] if self.verlet is not None else [])
                                     + ["density (eq. 1)", "pressure force (eq. 2)"], 0.0)

    @staticmethod
    def provides(values):
        fields = {"density": "rho_i, eq. (1)", "pressure": "p_i = K rho_i^gamma", "sound_speed": "c_i",
                  "smoothing_length": "the kernel's support radius H_i (state.h)"}
        if values["h"] == "adaptive":
            fields["omega"] = "the grad-h factor Omega_i"
        return fields

    def join(self, effects):
        """The pair terms the scene's effects contribute (Effect.pair_terms), by stage;
        the all-pairs reference runs the pressure force only."""
        joined = [e for e in effects if e.pair_terms()]
        if self.verlet is None:
            other = [e for e in joined for ts in e.pair_terms().values() for t in ts if id(t) not in self._forms]
            if other:
                raise ConfigError(f"[effects.{other[0].name}] needs [effects.pressure] neighbours = \"verlet\" (its "
                                  "pair terms run in the neighbour list's passes; the all-pairs reference runs none)")
        self._joined, self._stage_passes = {}, {}
        for effect in joined:
            for stage, terms in effect.pair_terms().items():
                if stage not in self.STAGES:
                    raise ConfigError(f"[effects.{effect.name}] has pair terms for a stage '{stage}' the "
                                      f"{self.name} scheme has not (its stages: {', '.join(self.STAGES)})")
                self._joined.setdefault(stage, []).append((effect, tuple(terms)))

    def form(self, term, equal_h=False):
        """The form of a contributed `term` this scheme runs (eq. 2's: the class
        docstring), on a list whose particles have one H (`equal_h`) or not."""
        forms = self._forms.get(id(term))
        return term if forms is None else forms[equal_h]

    def _own_terms(self, stage):
        """The scheme's own terms of a stage: eq. (1) and the EOS with a fixed h (the
        adaptive solve sums them)."""
        return (self._sph.DENSITY,) if stage == "density" and not self.adaptive else ()

    def _scheme_terms(self):
        """The scheme's own terms of every stage beyond eq. (1) (the container holds
        what they read): none here."""
        return ()

    def prepare(self, state):
        """Every particle's support radius is h (a resumed run brings its own); adaptive,
        the first guess is eta (m_i / mean density of [star])^(1/3), which the first
        solve corrects."""
        if state.h is None or state.h.shape[0] != state.n:
            if self.adaptive:
                mean = self.star["M"] / (4.0 / 3.0 * np.pi * self.star["R"] ** 3)
                state.h = self.eta * (state.m / mean) ** (1.0 / 3.0)
            else:
                state.h = np.full(state.n, self.h)

    def _allocate(self, state):
        if self.rho is None or self.rho.shape[0] != state.n:
            self.rho, self.p, self.c = (np.empty(state.n) for _ in range(3))
            # the particles in the neighbour list's cell order: the fields every term of
            # the scene declares, every form of each (the density's and the EOS's even
            # where the adaptive solve computes them)
            forms = []
            for stage in self._joined.values():
                for _, ts in stage:
                    for t in ts:
                        forms += [f for f in self._forms.get(id(t), (t,)) if f not in forms]
            terms = (self._sph.DENSITY,) + self._scheme_terms() + tuple(forms)
            constants = {"kernel": self.kernel, "K": self.K, "gamma": self.gamma}
            for stage in self._joined.values():
                for effect, _ in stage:
                    constants.update(effect.pair_constants())
            self._sorted = self._passes.empty_particles(terms, state.n, constants)
            self.omega = np.ones(state.n)
            self._h_sorted, self._limit = np.empty(state.n), np.empty(state.n)
            self._omega_sorted, self._status = np.ones(state.n), np.empty(state.n, dtype=np.int64)
        state.fields.update(density=self.rho, pressure=self.p, sound_speed=self.c)

    def accelerate(self, state, a):
        """The step's passes (the module docstring, 1-5)."""
        if (self.rho is None or state.h is None or self.rho.shape[0] != state.n
                or state.fields.get("density") is not self.rho):
            self.prepare(state)
            self._allocate(state)
        if self.verlet is None:
            return self._accelerate_all_pairs(state, a)
        nl = self.verlet
        t0 = perf_counter()
        resumed = self.adaptive and self._same_state
        if self.adaptive and not resumed:
            self._first_guess(state)  # before the list's check, which then keeps room for it
        P = self._update_list(state)  # 1.
        t1 = perf_counter()
        if self.adaptive:
            P = self._solve_adaptive(state, resumed)  # 2.
            t1 += self._rebuild_seconds
        self._run_stage("density", state, nl, P)  # 3.
        t2 = perf_counter()
        for stage in self.STAGES[1:]:  # 4. (and a subclass's own stages before it: schemes/iad.py)
            self._run_stage(stage, state, nl, P)
        self._loops.scatter_sorted(nl.perm, P, self.rho, self.p, self.c, a)  # 5.
        t3 = perf_counter()
        self.seconds["neighbour lists"] += t1 - t0
        self.seconds["density (eq. 1)"] += t2 - t1
        self.seconds["pressure force (eq. 2)"] += t3 - t2
        self.pair_evaluations += 2 * nl.entries

    def _run_stage(self, stage, state, nl, P):
        """One pass over the list: the scheme's own terms of the stage and those the
        effects contribute to it, in this scheme's forms (each effect first readies what
        its terms read, before_pass)."""
        joined = self._joined.get(stage, ())
        for effect, _ in joined:
            effect.before_pass(stage, state, nl, P)
        # the pass of these terms, looked up by what chooses them: hashing the frozen
        # terms themselves cost 4 us a pass, 2 % of the production run
        equal_h = bool(nl.equal_h)
        key = (stage, equal_h, P._fields, int(P.kernel))
        loop = self._stage_passes.get(key)
        if loop is None:
            terms = self._own_terms(stage) + tuple(self.form(t, equal_h) for _, ts in joined for t in ts)
            loop = self._stage_passes[key] = self._passes.pair_pass(terms, P) if terms else None
        if loop is not None:
            loop(P, nl)

    def _update_list(self, state, rebuild=False):
        """The list valid for state.x and state.h (built again with `rebuild`), and the
        particles in its cell order."""
        nl, P = self.verlet, self._sorted
        if rebuild:
            nl.build(state.x, state.h, state.step)
        if nl.update(state.x, state.h, state.m, state.step) or rebuild or P.m is not nl.m:
            # a new list: new arrays of x, 1/h and m in its cell order (nl.X, ...), which
            # each update refreshes in place
            P = self._sorted = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
        return P

    def _first_guess(self, state):
        """state.h becomes the solve's first guess: the last two steps' H extrapolated
        (within 10 %). Off by O(dt^2), it is most often within one Newton step of the
        solution (neighbours/smoothing.py)."""
        from toystar.neighbours.smoothing import extrapolate

        if self._h_before is not None and self._h_before.shape == state.h.shape:
            extrapolate(state.h, self._h_before)
        else:
            self._h_before = state.h.copy()

    def _solve_adaptive(self, state, resumed=False):
        """H_i and rho_i together (neighbours/smoothing.py) from the guesses state.h,
        the list rebuilt for the particles whose H outgrew it; state.h and self.omega
        take the solution. `resumed`: the state a resumed run's snapshot saved, whose
        solution it saved too."""
        from toystar.errors import NumericalError
        from toystar.neighbours.smoothing import CONVERGED, FAILED, GROW, solve_smoothing_lengths, take_solution

        nl, P = self.verlet, self._sorted
        self._rebuild_seconds = 0.0
        if resumed:
            self._same_state = False
            if self._saved_solution is not None:
                take_solution(nl.perm, *self._saved_solution, P.rho, P.p, P.c, P.pressure_factor,
                              self._omega_sorted, self.K, self.gamma)
                self.omega[nl.perm] = self._omega_sorted
                self._saved_solution = None
                return P
        for _ in range(MOST_REBUILD_ROUNDS):
            perm = nl.perm
            status = solve_smoothing_lengths(P, nl, state.h, self.omega, self.eta, self._h_sorted, self._limit,
                                             self._omega_sorted, self._status, self.tolerance)
            worst = int(status.max()) if status.shape[0] else CONVERGED
            if worst == CONVERGED:
                return P
            if worst == FAILED:
                k = int(np.argmax(status == FAILED))
                raise NumericalError(f"adaptive smoothing length of particle id {state.ids[perm[k]]} did not "
                                     f"converge at step {state.step}, t = {state.t:.6g} (H = {self._h_sorted[k]:.6g})")
            assert worst == GROW
            t0 = perf_counter()
            P = self._update_list(state, rebuild=True)  # the list for the grown guesses
            self._rebuild_seconds += perf_counter() - t0
        k = int(np.argmax(self._status == GROW))
        raise NumericalError(f"adaptive smoothing length of particle id {state.ids[nl.perm[k]]} still outgrows the "
                             f"neighbour list after {MOST_REBUILD_ROUNDS} rebuilds at step {state.step}, t = "
                             f"{state.t:.6g} (H = {self._h_sorted[k]:.6g}: an isolated particle?)")

    def _accelerate_all_pairs(self, state, a):
        from toystar.physics.eos import equation_of_state

        t0 = perf_counter()
        ref = self._reference
        if self.adaptive:
            ref.adaptive_density_all_pairs(state.x, state.m, self.eta, self.kernel, state.h, self.rho, self.omega)
        else:
            ref.density_all_pairs(state.x, state.m, state.h, self.kernel, self.rho)
        equation_of_state(self.rho, self.K, self.gamma, self.p, self.c)
        t1 = perf_counter()
        if self.adaptive:
            ref.pressure_acceleration_grad_h_all_pairs(state.x, state.m, self.rho, self.p, self.omega, state.h,
                                                       self.kernel, a)
        else:
            ref.pressure_acceleration_all_pairs(state.x, state.m, self.rho, self.p, state.h, self.kernel, a)
        self.seconds["density (eq. 1)"] += t1 - t0
        self.seconds["pressure force (eq. 2)"] += perf_counter() - t1
        self.pair_evaluations += 2 * state.n * state.n

    def attributes(self):
        return {"h": self.h, "eta": self.eta} if self.adaptive else {"h": self.h}

    def snapshot_fields(self, state):
        if self.rho is None:
            return {}
        fields = {"density": self.rho, "pressure": self.p, "sound_speed": self.c, "smoothing_length": state.h}
        if self.adaptive:  # the grad-h factor of the force
            fields["omega"] = self.omega
        return fields

    def summary_entries(self, state):
        out = {"central_density": float(np.max(self.rho)), "pair_evaluations": self.pair_evaluations}
        if self.verlet is not None:
            out["neighbour_list_builds"] = self.verlet.builds
        return out

    def time_split(self):
        return dict(self.seconds)

    def restart_data(self):
        if self.verlet is None or self.verlet.x_ref is None:
            return {}
        # the list is a function of these alone: a resumed run rebuilds the same list
        data = {f"neighbour_{k}": v for k, v in self.verlet.state().items()}
        if self._h_before is not None:  # the adaptive H's first guess needs the step before's
            data["smoothing_lengths_before"] = self._h_before
        return data

    def restore(self, data, state, fields):
        saved = {k[len("neighbour_"):]: v for k, v in data.items() if k.startswith("neighbour_")}
        self.prepare(state)
        if self.adaptive and "smoothing_lengths_before" in data:
            self._h_before = np.array(data["smoothing_lengths_before"], dtype=np.float64)
            # the snapshot's H, rho and Omega (its density and omega fields) were solved at
            # its positions: the resumed run's first force takes them, as the uninterrupted
            # run's next step does (a solve again from a one-step Newton H need not stop
            # there, neighbours/smoothing.py); a file without them solves again from its H
            self._same_state = True
            if "density" in fields and "omega" in fields:
                solution = tuple(np.array(fields[k], dtype=np.float64) for k in ("density", "omega"))
                if all(a.shape == (state.n,) for a in solution):
                    self._saved_solution = solution
        if self.verlet is not None and "reference_positions" in saved:
            self.verlet.restore(saved, state.h)
