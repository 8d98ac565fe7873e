"""The bench's report: the table ``benchmarks/bench.py`` prints (docs/performance.md
shows it) against the targets, and the scaling figure, from the results that
:mod:`bench_measurements` returns."""

TARGETS = {
    "production_s": 0.25, "speedup": 25.0, "flatness": 2.0, "step_1e6_s": 0.5,
    "long_run_s": 60.0, "process_warm_s": 1.2, "process_cold_s": 20.0, "rss_per_particle": 1024.0,
    "scene_cost_ratio": 20.0, "adaptive_ratio": 2.0, "outside_loop_s": 0.8, "loaded_ratio": 1.15,
}


def _fmt_s(t):
    return f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s"


def _split_line(split):
    return ", ".join(f"{what} {_fmt_s(seconds)}" for what, seconds in split.items())


def report(results):
    """The table the command prints (and docs/performance.md shows)."""
    m = results["machine"]
    out = []
    add = out.append
    add(f"machine: {m['cpu']}, {m['cores']} cores, numba {m['numba']} with "
        f"{m['numba_threads']} threads ({m['threading_layer']}), Python {m['python']}")
    if "speed_check_us" in results:
        before, after = results["speed_check_us"]
        add(f"speed check (one serial density pass, N = 1000; lower is faster): {before:.0f} us before, "
            f"{after:.0f} us after")
    if "production" in results:
        p = results["production"]
        f, b = p["fast"], p["baseline"]
        scaled = f" (from {b['steps']} steps, scaled)" if b["steps"] != f["steps"] else ""
        add("")
        add(f"production run (N = 1000, {f['steps']} steps), time loop incl. snapshots, warm"
            + (" (--quick: shortened)" if results.get("quick") else "") + ":")
        add(f"  toystar (Verlet list)   median {_fmt_s(f['median'])}, best {_fmt_s(f['best'])} "
            f"of {f['repeats']}   (target <= {TARGETS['production_s']} s)")
        add(f"  honest baseline         {_fmt_s(b['seconds'])}{scaled}, best of {b['repeats']}: parallel O(N^2) "
            f"numba loop (benchmarks/baseline.py)")
        add(f"  toystar / baseline      {p['speedup']:.1f}x faster   (target >= {TARGETS['speedup']:g}x)")
        if f.get("pair_evaluations"):  # every pair term of both passes (a list's skin entries too)
            add(f"  all in, per pair term   {f['median'] * m['numba_threads'] / f['pair_evaluations'] * 1e9:.1f} ns "
                f"a core ({f['pair_evaluations']:.3g} pair terms, the median time loop on "
                f"{m['numba_threads']} threads)")
        base_error = (f"baseline {100 * b['density_rms_error']:.2f} %" if b["steps"] == f["steps"]
                      else f"baseline after {b['steps']} steps {100 * b['density_rms_error']:.2f} %")
        add(f"  interior density error  {100 * f['density_rms_error']:.2f} % rms "
            f"({base_error}), {f['neighbour_list_builds']} list builds")
        add(f"  where the time goes (medians): {_split_line(f['time_split'])}")
        add(f"  floor: {f['steps']} pressure evaluations at the final state on a list without "
            f"skin ({f['floor']['entries_per_particle']:.1f} neighbours each), no list builds, "
            f"no outputs: {_fmt_s(f['floor']['seconds'])}")
    if results.get("scaling"):
        add("")
        add("scaling, h = 0.2 (1000/N)^(1/3), mk_ini ball, list rebuilt every step, medians:")
        add(f"  {'N':>9} {'step':>10} {'per particle-step':>18} {'of which list build':>20} "
            f"{'neighbours':>10} {'pair terms/s':>13}")
        for s in results["scaling"]:
            build = s["list_build"]["median"]
            add(f"  {s['N']:>9} {_fmt_s(s['step']['median']):>10} "
                f"{s['per_particle_step'] * 1e9:>15.0f} ns {build / s['N'] * 1e9:>17.0f} ns "
                f"{s['neighbours_per_particle']:>10.1f} {s['pair_terms_per_second']:>13.3g}")
        big = [s["per_particle_step"] for s in results["scaling"] if s["N"] >= 10_000]
        if len(big) >= 2:
            add(f"  cost per particle-step, max/min over N >= 1e4: {max(big) / min(big):.2f} "
                f"(target <= {TARGETS['flatness']:g})")
    if "scene_cost" in results:
        sc = results["scene_cost"]
        full, light = sc["per_step"]["full"]["best"], sc["per_step"]["gravity_damping"]["best"]
        add("")
        add(f"cost follows the scene, N = {sc['N']}, best of {sc['per_step']['full']['repeats']} "
            f"x {sc['steps']} steps:")
        add(f"  pressure + gravity + damping  {_fmt_s(full)} per step")
        add(f"  gravity + damping             {_fmt_s(light)} per step")
        add(f"  ratio                         {sc['ratio']:.0f}x   (target >= {TARGETS['scene_cost_ratio']:g}x)")
    if results.get("gravity_cost"):
        add("")
        add("what self-gravity costs: one force evaluation (mk_ini ball, softening = h scaled), and a "
            "whole step of the star (pressure + gravity + damping):")
        add(f"  {'N':>7} {'a = -lambda x':>13} {'tree':>10} {'direct sum':>12} {'tree error':>10} "
            f"{'step, linear':>13} {'step, self':>11} {'self/linear':>11}")
        for g in results["gravity_cost"]:
            direct = _fmt_s(g["direct_s"]) + ("" if g["direct_measured"] else "*")
            error = f"{100 * g['tree_rms_error']:.2f} %" if "tree_rms_error" in g else "-"
            add(f"  {g['N']:>7} {g['linear_s'] * 1e6:>10.0f} us {_fmt_s(g['tree_s']):>10} {direct:>12} {error:>10} "
                f"{_fmt_s(g['step_linear_s']):>13} {_fmt_s(g['step_self_s']):>11} "
                f"{g['step_self_s'] / g['step_linear_s']:>10.1f}x")
        add("  (tree: theta = 0.5; error: rms |a_tree - a_direct| / rms |a|; * scaled as N^2 from the "
            "largest N measured)")
    if "adaptive_cost" in results:
        ad = results["adaptive_cost"]
        f, a = ad["fixed"], ad["adaptive"]
        add("")
        add(f"adaptive smoothing lengths, the production run, alternating, median (best) of {f['repeats']}:")
        add(f"  h = 0.2                {_fmt_s(f['median'])} ({_fmt_s(f['best'])}), interior density error "
            f"{100 * f['density_rms_error']:.2f} %")
        add(f"  h = \"adaptive\"         {_fmt_s(a['median'])} ({_fmt_s(a['best'])}), interior density error "
            f"{100 * a['density_rms_error']:.2f} %")
        add(f"  ratio                  {ad['ratio']:.2f}x, median of the rounds' ratios (of the medians: "
            f"{ad.get('ratio_of_medians', ad['ratio']):.2f}x)   (target <= {TARGETS['adaptive_ratio']:g}x)")
        add(f"  where the adaptive run's time goes: {_split_line(a['time_split'])}")
    if "loaded_machine" in results:
        lm = results["loaded_machine"]
        d, o = lm["default"], lm["one thread"]
        add("")
        add(f"the production run to t = {lm['t_end']:g} beside {lm['busy_processes']} busy processes (one a core), "
            f"alternating, median (best) of {d['repeats']}:")
        add(f"  default threads {_fmt_s(d['median'])} ({_fmt_s(d['best'])}), one thread {_fmt_s(o['median'])} "
            f"({_fmt_s(o['best'])}): {lm['ratio']:.2f}x, median of the rounds' ratios   "
            f"(target <= {TARGETS['loaded_ratio']:g}x)")
    if results.get("peer"):
        add("")
        add("a peer on the same problem: PySPH, Table 1 from the same particle file, alternating "
            "(benchmarks/pysph_peer.py), time loops, median of the rounds' ratios:")
        add(f"  (after one step the two codes' densities agree to "
            f"{results['peer']['one_step_density_agreement']:.1e})")
        for name, r in results["peer"]["rows"].items():
            if name.startswith("PySPH"):
                add(f"  {name:38s} {_fmt_s(r['median_seconds'])}: {r['ratio']:.2f}x {r['against']} "
                    f"({r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f}), interior rms {100 * r['rms']:.2f} %")
            else:
                add(f"  {name:38s} {_fmt_s(r['median_seconds'])}, interior rms {100 * r['rms']:.2f} %")
    if results.get("phantom"):
        add("")
        add("a peer on the same problem: Phantom, toystar's adaptive h from the same particle file, alternating "
            "(benchmarks/phantom_peer.py), Phantom's wall time over toystar's time loop, median of the rounds:")
        for c in results["phantom"]["checks"]:
            solves = c.get("phantom_h_solves_toystar_density")
            add(f"  N = {c['N']}: at t = 0 "
                + (f"Phantom's h solves toystar's density equation to {solves:.1e}, " if solves is not None else "")
                + f"densities agree to {c['density_agreement_t0']:.1e}; kinetic + potential energy to "
                f"{c['mechanical_energy_agreement']:.1e} of |E(0)| to t = {c['t_end']:g}, the total to "
                f"{c['total_energy_agreement']:.1e}")
        for r in results["phantom"]["rows"]:
            add(f"  N = {r['N']:>7} to t = {r['t_end']:g}, {r['threads']} thread(s): Phantom "
                f"{_fmt_s(r['phantom_wall_median_s'])}, toystar {_fmt_s(r['toystar_loop_median_s'])}: "
                f"{r['ratio']:.2f}x ({r['ratio_range'][0]:.2f}-{r['ratio_range'][1]:.2f})")
    if "process" in results:
        q = results["process"]
        add("")
        add("`toystar run params.toml`, whole process (plot and HDF5 included):")
        if q["cold"] is not None:
            add(f"  cold (empty numba cache) {_fmt_s(q['cold'])}   "
                f"(target <= {TARGETS['process_cold_s']:g} s)")
        add(f"  warm  median {_fmt_s(q['warm']['median'])}, best {_fmt_s(q['warm']['best'])} of "
            f"{q['warm']['repeats']}   (target <= {TARGETS['process_warm_s']:g} s)")
        if "outside_loop_warm" in q:
            add(f"  outside the time loop (whole process - time loop, each warm run): median "
                f"{_fmt_s(q['outside_loop_warm']['median'])}, best {_fmt_s(q['outside_loop_warm']['best'])}   "
                f"(target <= {TARGETS['outside_loop_s']:g} s)")
        parts = {"interpreter start": q["interpreter"]["median"],
                 "importing numpy, numba, h5py and toystar": q["import"]["median"]}
        if q.get("set_up_seconds_last_warm") is not None:
            parts["before the loop (initial state, first force: numba loads the cached loops)"] = \
                q["set_up_seconds_last_warm"]
        parts["time loop"] = q["compute_seconds_last_warm"]
        outputs = q.get("final_outputs_last_warm") or {}
        figures = [what for what in outputs if what.endswith(".png")]
        for what, seconds in outputs.items():
            parts[what + (" (importing matplotlib too)" if figures and what == figures[0] else "")] = seconds
        # (the imports are timed in processes of their own: the parts need not add up to the whole)
        add("  of which (the last warm run): " + ", ".join(f"{what} {_fmt_s(t)}" for what, t in parts.items()))
    if "memory" in results:
        mem = results["memory"]
        add("")
        add(f"peak RSS at N = {mem['N']}: {mem['peak_rss_bytes'] / 2 ** 20:.0f} MiB = "
            f"{mem['bytes_per_particle']:.0f} bytes per particle   (target <= {TARGETS['rss_per_particle']:g})")
    if "long_run" in results:
        lr = results["long_run"]
        add("")
        add(f"full run N = {lr['N']} to t = 20 ({lr['steps']} steps, {lr['neighbour_list_builds']} list "
            f"builds): {_fmt_s(lr['wall'])} wall, time loop {_fmt_s(lr['compute_seconds'])}   "
            f"(target <= {TARGETS['long_run_s']:g} s)")
        add(f"  where the time goes: {_split_line(lr['time_split'])}")
    return "\n".join(out)


def scaling_plot(results, path):
    """Log-log plot of the time per step against N, with the O(N) line through N = 1e4."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    rows = results["scaling"]
    n = np.array([s["N"] for s in rows], dtype=float)
    step = np.array([s["step"]["median"] for s in rows])
    force = np.array([s["force_evaluation"]["median"] for s in rows])
    fig, ax = plt.subplots(figsize=(5.5, 4.0), dpi=110)
    ax.loglog(n, step, "o-", label="leapfrog step, list rebuilt (median)")
    ax.loglog(n, force, "s--", ms=4, label="force evaluation on a standing list")
    anchor = n.tolist().index(10_000) if 10_000 in n else 0
    ax.loglog(n, step[anchor] * n / n[anchor], "k:", label="O(N) through N = 1e4")
    ax.plot([1e6], [TARGETS["step_1e6_s"]], "rv", label="target: one step at N = 1e6")
    if "production" in results:
        p = results["production"]
        steps = p["fast"]["steps"]
        ax.plot([1000], [p["baseline"]["seconds"] / steps], "s", color="tab:red",
                label=f"parallel O(N²) baseline, N = 1000 ({p['speedup']:.0f}x slower)")
    ax.set_xlabel("N particles (h = 0.2 (1000/N)^(1/3))")
    ax.set_ylabel("wall time per leapfrog step [s]")
    m = results["machine"]
    ax.set_title(f"{m['cores']} cores, {m['numba_threads']} numba threads", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
