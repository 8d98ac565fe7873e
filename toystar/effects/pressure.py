"""The SPH pressure force of a polytropic gas: the sheet's eq. (1) and (2)."""

from math import sqrt
from time import perf_counter

import numpy as np

from toystar.effects.base import Effect
from toystar.physics import KERNEL_HELP, KERNELS
from toystar.schema import Param, one_of, positive


def _skin_range(v):
    # a list of radius 11 H holds every pair of any star one would run; beyond, the cell
    # arithmetic overflows (skin = 1e300 was an OverflowError inside the first step)
    return None if 0 <= v <= 10 else f"must be in [0, 10], got {v}"


class Pressure(Effect):
    """SPH pressure force of a polytropic gas.

    rho_i = sum_j m_j W(r_ij, H_i)                                        (sheet eq. 1)
    p_i = K rho_i^gamma,  gamma = 1 + 1/n,  c_i = sqrt(gamma p_i / rho_i)
    dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W(r_ij, H_ij)   (sheet eq. 2)

    K and n come from [star]. Every particle has its own support radius H_i
    (state.h); with ``h`` a number, all are h (the sheet's fixed smoothing length), and
    H_ij = H. The pair terms are in toystar/physics/sph.py, the loops that run them in
    toystar/neighbours/loops.py.
    """

    name = "pressure"
    summary = "SPH density (eq. 1), polytropic EOS and pressure force (eq. 2)"
    equation = "dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij, p = K rho^(1+1/n)"
    params = {
        "h": Param("float", 0.2, "smoothing length: the kernel's support radius", positive),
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
        # the compiled parts, imported only when a scene with pressure runs
        from toystar.neighbours import loops
        from toystar.neighbours.verlet import VerletList
        from toystar.physics import reference

        self._loops, self._reference = loops, reference
        self.h = values["h"]
        self.kernel = KERNELS[values["kernel"]]
        self.K = star["K"]
        self.gamma = 1.0 + 1.0 / star["n"]
        # h is fixed: the list need not watch the smoothing lengths change
        self.verlet = VerletList(values["skin"], fixed_h=True) if values["neighbours"] == "verlet" else None
        self.rho = self.p = self.c = None
        self.pair_evaluations = 0  # (i, j) terms visited, density and force passes together
        # wall seconds in the neighbour search (a Verlet list only), eq. (1) with the EOS, and
        # eq. (2)
        self.seconds = dict.fromkeys((["neighbour lists"] if self.verlet is not None else [])
                                     + ["density (eq. 1)", "pressure force (eq. 2)"], 0.0)

    def prepare(self, state):
        """Every particle's support radius is h (a resumed run brings its own)."""
        if state.h is None or state.h.shape[0] != state.n:
            state.h = np.full(state.n, self.h)

    def _allocate(self, state):
        if self.rho is None or self.rho.shape[0] != state.n:
            from toystar.physics.particles import empty_particles

            self.rho, self.p, self.c = (np.empty(state.n) for _ in range(3))
            # the particles in the neighbour list's cell order, and their acceleration
            self._sorted = empty_particles(state.n, self.kernel, self.K, self.gamma)
            self._a_sorted = np.empty((state.n, 3))
        state.fields.update(density=self.rho, pressure=self.p, sound_speed=self.c)

    def accelerate(self, state, a):
        if (self.rho is None or state.h is None or self.rho.shape[0] != state.n
                or state.fields.get("density") is not self.rho):
            self.prepare(state)
            self._allocate(state)
        if self.verlet is None:
            return self._accelerate_all_pairs(state, a)
        nl, P, loops = self.verlet, self._sorted, self._loops
        t0 = perf_counter()
        if nl.update(state.x, state.h, state.m, state.step) or P.m is not nl.m:
            # a new list: new arrays of x, 1/h and m in its cell order (nl.X, ...), which
            # each update refreshes in place
            P = self._sorted = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
        t1 = perf_counter()
        loops.density_pass(P, nl, None)
        t2 = perf_counter()
        # one H for all (fixed h): the term that need not read H_j (the same terms)
        force = loops.pressure_force_equal_h_pass if nl.equal_h else loops.pressure_force_pass
        force(P, nl, self._a_sorted)
        loops.scatter_sorted(nl.perm, P, self._a_sorted, self.rho, self.p, self.c, a)
        t3 = perf_counter()
        self.seconds["neighbour lists"] += t1 - t0
        self.seconds["density (eq. 1)"] += t2 - t1
        self.seconds["pressure force (eq. 2)"] += t3 - t2
        self.pair_evaluations += 2 * nl.entries

    def _accelerate_all_pairs(self, state, a):
        from toystar.physics.eos import equation_of_state

        t0 = perf_counter()
        self._reference.density_all_pairs(state.x, state.m, state.h, self.kernel, self.rho)
        equation_of_state(self.rho, self.K, self.gamma, self.p, self.c)
        t1 = perf_counter()
        self._reference.pressure_acceleration_all_pairs(state.x, state.m, self.rho, self.p, state.h,
                                                        self.kernel, a)
        self.seconds["density (eq. 1)"] += t1 - t0
        self.seconds["pressure force (eq. 2)"] += perf_counter() - t1
        self.pair_evaluations += 2 * state.n * state.n

    def internal_energy(self):
        """u = K rho^(gamma - 1) / (gamma - 1) per unit mass."""
        from toystar.physics.eos import internal_energy

        return internal_energy(self.rho, self.K, self.gamma)

    def energies(self, state):
        return {"internal": float(np.sum(state.m * self.internal_energy()))}

    def attributes(self):
        return {"h": self.h}

    def snapshot_fields(self, state):
        if self.rho is None:
            return {}
        return {"Density": self.rho, "Pressure": self.p, "SoundSpeed": self.c,
                "InternalEnergy": self.internal_energy(), "SmoothingLength": state.h}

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
        return {f"neighbour_{k}": v for k, v in self.verlet.state().items()}

    def restore(self, data, state):
        saved = {k[len("neighbour_"):]: v for k, v in data.items() if k.startswith("neighbour_")}
        self.prepare(state)
        if self.verlet is not None and "reference_positions" in saved:
            self.verlet.restore(saved, state.h)
