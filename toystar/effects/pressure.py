"""The SPH pressure force of a polytropic gas: the sheet's eq. (1) and (2)."""

from math import sqrt
from time import perf_counter

import numpy as np

from toystar.effects.base import Effect
from toystar.errors import ConfigError
from toystar.physics import KERNEL_HELP, KERNELS
from toystar.schema import Param, one_of, positive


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


class Pressure(Effect):
    """SPH pressure force of a polytropic gas.

    rho_i = sum_j m_j W(r_ij, H_i)                                        (sheet eq. 1)
    p_i = K rho_i^gamma,  gamma = 1 + 1/n,  c_i = sqrt(gamma p_i / rho_i)
    dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W(r_ij, H_ij)   (sheet eq. 2)

    K and n come from [star]. Every particle has its own support radius H_i
    (state.h); with ``h`` a number, all are h (the sheet's fixed smoothing length), and
    H_ij = H. The pair terms are in toystar/physics/sph.py; the passes that run them
    (toystar/compile/pair_passes.py) are composed from them and from the terms the
    scene's other effects register (Effect.pair_terms), which this effect's passes run.

    With ``h = "adaptive"`` each H_i follows the density, H_i = eta (m_i/rho_i)^(1/3)
    (about 4 pi/3 eta^3 neighbours), solved together with rho_i every step
    (toystar/neighbours/smoothing.py), and the force carries the grad-h terms
    (Springel & Hernquist 2002):
    dv_i/dt = -sum_j m_j [p_i/(Omega_i rho_i^2) grad W(H_i) + p_j/(Omega_j rho_j^2) grad W(H_j)].
    """

    name = "pressure"
    summary = "SPH density (eq. 1), polytropic EOS and pressure force (eq. 2)"
    equation = "dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij, p = K rho^(1+1/n)"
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
        self.star = star
        self.K = star["K"]
        self.gamma = 1.0 + 1.0 / star["n"]
        # with a fixed h the list need not watch the smoothing lengths change
        self.verlet = (VerletList(values["skin"], fixed_h=not self.adaptive) if values["neighbours"] == "verlet"
                       else None)
        self.rho = self.p = self.c = None
        # {stage: [(effect, its pair terms)]} of the scene's other effects whose terms
        # join this effect's passes over the list (join sets it)
        self._joined = {}
        self._stage_passes = {}
        self.pair_evaluations = 0  # (i, j) terms visited, density and force passes together
        # wall seconds in the neighbour search (a Verlet list only), eq. (1) with the EOS, and
        # eq. (2)
        self.seconds = dict.fromkeys((["neighbour lists"] if self.verlet is not None else [])
                                     + ["density (eq. 1)", "pressure force (eq. 2)"], 0.0)

    def join(self, effects):
        """The pair terms the scene's other effects register (Effect.pair_terms) join
        this effect's passes: the density stage's or the force stage's."""
        joined = [e for e in effects if e is not self and e.pair_terms()]
        if joined and self.verlet is None:
            raise ConfigError(f"[effects.{joined[0].name}] needs [effects.pressure] neighbours = \"verlet\" (its "
                              "pair terms run in the neighbour list's passes; the all-pairs reference runs none)")
        self._joined, self._stage_passes = {}, {}
        for effect in joined:
            for stage, terms in effect.pair_terms().items():
                self._joined.setdefault(stage, []).append((effect, tuple(terms)))

    def _own_terms(self):
        sph = self._sph
        return (sph.PRESSURE_FORCE_GRAD_H,) if self.adaptive else (sph.DENSITY, sph.PRESSURE_FORCE,
                                                                  sph.PRESSURE_FORCE_EQUAL_H)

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
            # the scene declares (the density's and the EOS's even where the adaptive
            # solve computes them)
            terms = (self._sph.DENSITY,) + self._own_terms() + tuple(
                t for stage in self._joined.values() for _, ts in stage for t in ts)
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
        if (self.rho is None or state.h is None or self.rho.shape[0] != state.n
                or state.fields.get("density") is not self.rho):
            self.prepare(state)
            self._allocate(state)
        if self.verlet is None:
            return self._accelerate_all_pairs(state, a)
        nl, P, sph = self.verlet, self._sorted, self._sph
        t0 = perf_counter()
        resumed = self.adaptive and self._same_state
        if self.adaptive and not resumed:
            self._first_guess(state)  # before the list's check, which then keeps room for it
        P = self._update_list(state)
        t1 = perf_counter()
        if self.adaptive:
            P = self._solve_adaptive(state, resumed)
            t1 += self._rebuild_seconds
            density, force = (), sph.PRESSURE_FORCE_GRAD_H
        else:
            # one H for all (fixed h): the term that need not read H_j (the same terms)
            density, force = (sph.DENSITY,), sph.PRESSURE_FORCE_EQUAL_H if nl.equal_h else sph.PRESSURE_FORCE
        self._run_stage("density", density, state, nl, P)
        t2 = perf_counter()
        self._run_stage("force", (force,), state, nl, P)
        self._loops.scatter_sorted(nl.perm, P, self.rho, self.p, self.c, a)
        t3 = perf_counter()
        self.seconds["neighbour lists"] += t1 - t0
        self.seconds["density (eq. 1)"] += t2 - t1
        self.seconds["pressure force (eq. 2)"] += t3 - t2
        self.pair_evaluations += 2 * nl.entries

    def _run_stage(self, stage, own, state, nl, P):
        """One pass over the list: this effect's terms of the stage and those the other
        effects join to it (each effect first readies what its terms read, before_pass)."""
        joined = self._joined.get(stage, ())
        for effect, _ in joined:
            effect.before_pass(stage, state, nl, P)
        # the pass of these terms, looked up by the terms' identities (module constants):
        # hashing the frozen terms themselves cost 4 us a pass, 2 % of the production run
        key = (stage, *map(id, own), P._fields, int(P.kernel))
        loop = self._stage_passes.get(key)
        if loop is None:
            terms = own + tuple(t for _, ts in joined for t in ts)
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

    def internal_energy(self):
        """u = K rho^(gamma - 1) / (gamma - 1) per unit mass."""
        from toystar.physics.eos import internal_energy

        return internal_energy(self.rho, self.K, self.gamma)

    def energies(self, state):
        return {"internal": float(np.sum(state.m * self.internal_energy()))}

    @staticmethod
    def provides(values):
        fields = {"density": "rho_i, eq. (1)", "pressure": "p_i = K rho_i^gamma", "sound_speed": "c_i",
                  "smoothing_length": "the kernel's support radius H_i (state.h)"}
        if values["h"] == "adaptive":
            fields["omega"] = "the grad-h factor Omega_i"
        return fields

    def attributes(self):
        return {"h": self.h, "eta": self.eta} if self.adaptive else {"h": self.h}

    def snapshot_fields(self, state):
        if self.rho is None:
            return {}
        fields = {"density": self.rho, "pressure": self.p, "sound_speed": self.c,
                  "internal_energy": self.internal_energy(), "smoothing_length": state.h}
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

    def time_scales(self, state):
        speed = self.c + np.sqrt(np.sum(state.v ** 2, axis=1))
        amax = float(np.sqrt(np.max(np.sum(state.a ** 2, axis=1)))) if state.n else 0.0
        h = float(np.min(state.h))  # the smallest support: the shortest crossing
        scales = {"sound crossing h/(c+|v|)": float(h / np.max(speed))}
        if amax > 0.0:
            scales["acceleration sqrt(h/|a|)"] = sqrt(h / amax)
        return scales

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
