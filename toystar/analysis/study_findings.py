"""The findings of a study, computed from its results table: the fitted convergence
orders, the stability limits, the cheapest runs that reach given errors, the Pareto
fronts of density error and of breathing error against run time, and where Table 1's
run sits on the first.
A run's time (time_s) is its time loop's CPU or wall-clock time, as the study's
[study] clock says.

Rows are the dicts of :func:`toystar.tools.study.execute`. Only runs with status "ok"
(stable, and for density runs settled) enter a fit, a front or a "cheapest".
"""

import math

import numpy as np

TIME_LABELS = {"cpu": "time of the time loop [s] (its CPU time, on one core)",
               "wall": "wall time of the time loop [s]"}
DERIVED = {"N": ("h", "eta"), "h": ("N", "eta")}  # on a scaled-h series these move together


def fit_order(x, y):
    """Least-squares slope p of log y = p log x + c: the observed order of y in x."""
    x, y = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    slope, _ = np.polyfit(x, y, 1)
    return float(slope)


def _ok(rows, kind):
    return [r for r in rows if r["kind"] == kind and r["status"] == "ok"]


def _in_series(rows, name):
    return [r for r in rows if name in r["series"].split(" | ")]


METRICS = {"density": "density_rms", "energy": "energy_error", "breathing": "breathing_error",
           "affine": "affine_error"}


def _metric(kind):
    return METRICS[kind]


def series_fits(rows, study, quick=False):
    """One fitted order per group of each series that names `fit`: the groups are the
    series' other axes (say, one fit per integrator)."""
    fits = []
    for s in study.series:
        if s.fit is None or (quick and s.quick is False):
            continue
        axes = {**s.axes, **(s.quick if quick else {})}
        grouping = [k for k in axes if k != s.fit
                    and not (axes.get("h") == ["scaled"] and k in DERIVED.get(s.fit, ()))]
        members = _in_series(_ok(rows, s.kind), s.name)
        groups = {}
        for r in members:
            x = r[s.fit]
            if x == "auto" or (s.fit_range and not s.fit_range[0] * (1 - 1e-9) <= x
                               <= s.fit_range[1] * (1 + 1e-9)):
                continue
            groups.setdefault(tuple(r[k] for k in grouping), []).append(r)
        for key, group in sorted(groups.items(), key=lambda kv: str(kv[0])):
            group.sort(key=lambda r: r[s.fit])
            xs = [r[s.fit] for r in group]
            ys = [r[_metric(s.kind)] for r in group]
            fit = {"kind": s.kind, "series": s.name, "axis": s.fit, "group": dict(zip(grouping, key)),
                   "points": len(group), "x": xs, "y": ys, "order": None}
            if len(set(xs)) >= 2 and all(y > 0 for y in ys):
                fit["order"] = fit_order(xs, ys)
            fits.append(fit)
    return fits


def stability(rows):
    """Per (kind, integrator, kernel, N, h, nu): the largest fixed dt that ran ok and the
    smallest that did not (unstable, or a density run that did not settle)."""
    table = {}
    for r in rows:
        if r["dt"] == "auto":
            continue
        key = (r["kind"], r["integrator"], r["kernel"], r["N"], r["h"], r["nu"], r["t_end"])
        entry = table.setdefault(key, {"stable": [], "failed": []})
        entry["stable" if r["status"] == "ok" else "failed"].append(r["dt"])
    out = []
    for (kind, integ, kernel, N, h, nu, _t_end), e in sorted(table.items(), key=lambda kv: str(kv[0])):
        if len(set(e["stable"] + e["failed"])) < 3:
            continue  # not a time-step series (several runs of one dt differ in something else)
        out.append({"kind": kind, "integrator": integ, "kernel": kernel, "N": N, "h": h, "nu": nu,
                    "largest_ok_dt": max(e["stable"], default=None),
                    "smallest_failed_dt": min(e["failed"], default=None)})
    return out


def pareto_front(points):
    """Indices of the points (cost, error) that no other point beats in both, by cost."""
    order = sorted(range(len(points)), key=lambda k: (points[k][0], points[k][1]))
    front, best = [], math.inf
    for k in order:
        if points[k][1] < best:
            front.append(k)
            best = points[k][1]
    return front


def cheapest(rows, metric, target):
    """The ok run of least time whose metric is at most target, or None."""
    hits = [r for r in rows if r["status"] == "ok" and r[metric] <= target]
    return min(hits, key=lambda r: r["time_s"]) if hits else None


def table1_position(density_ok, reference):
    """Where the reference run sits against the settled runs: what its time buys
    instead, and what its error costs instead."""
    if reference is None or reference.get("time_s") is None:
        return None
    t, err = reference["time_s"], reference["density_rms"]
    same_time = [r for r in density_ok if r["time_s"] <= t]
    same_error = [r for r in density_ok if r["density_rms"] <= err]
    best = min(same_time, key=lambda r: r["density_rms"]) if same_time else None
    cheap = min(same_error, key=lambda r: r["time_s"]) if same_error else None
    return {"reference": reference,
            "dominated_by": sum(1 for r in density_ok if r["time_s"] <= t and r["density_rms"] <= err),
            "settled_runs": len(density_ok),
            "same_time_best": best, "error_factor": err / best["density_rms"] if best else None,
            "same_error_cheapest": cheap, "time_factor": t / cheap["time_s"] if cheap else None}


def integrator_costs(energy_ok, targets):
    """For each energy-error target, the cheapest ok run of each integrator reaching it."""
    out = []
    for target in targets:
        per = {}
        for r in energy_ok:
            if r["energy_error"] <= target and (r["integrator"] not in per
                                                or r["time_s"] < per[r["integrator"]]["time_s"]):
                per[r["integrator"]] = r
        winner = min(per.values(), key=lambda r: r["time_s"])["integrator"] if per else None
        out.append({"target": target, "cheapest": per, "winner": winner})
    return out


def _viscosity_name(row):
    if not row.get("viscosity"):
        return "no viscosity"
    switch = row.get("switch", "none")
    return f"viscosity alpha {row['viscosity']:g}, " + ("no switch" if switch == "none" else f"{switch} switch")


def affine_runs(affine_ok):
    """The affine runs, one entry each (series, smoothing, viscosity: its switch), with
    I(t)'s largest eigenvalue error against the ODE over the run and at its end; and,
    where a series holds both, the ratio of its fixed-h error to its adaptive one (same
    viscosity), and of each viscous run's end error to the inviscid run's (same
    smoothing): what the viscosity, with or without its switch, adds to the error."""
    runs = [{"series": _first(r), "N": r["N"], "t_end": r["t_end"], "smoothing": r["smoothing"],
             "viscosity": _viscosity_name(r), "max_error": r["affine_error"], "end_error": r["affine_end_error"],
             "time_s": r["time_s"], "name": r["name"]} for r in affine_ok]
    index = {(e["series"], e["N"], e["smoothing"], e["viscosity"]): e for e in runs}
    for e in runs:
        other = index.get((e["series"], e["N"], "adaptive", e["viscosity"]))
        e["fixed_over_adaptive"] = (e["max_error"] / other["max_error"]
                                    if e["smoothing"] == "fixed" and other else None)
        inviscid = index.get((e["series"], e["N"], e["smoothing"], "no viscosity"))
        e["end_over_inviscid"] = (e["end_error"] / inviscid["end_error"]
                                  if inviscid and e["viscosity"] != "no viscosity" else None)
    return runs


def _first(row):
    return row["series"].split(" | ")[0]


def compute_findings(rows, study, quick=False):
    density_ok = _ok(rows, "density")
    energy_ok = _ok(rows, "energy")
    breathing_ok = _ok(rows, "breathing")
    affine_ok = _ok(rows, "affine")
    refs = [r for r in rows if r["kind"] == "density" and r["reference"]]
    front = pareto_front([(r["time_s"], r["density_rms"]) for r in density_ok])
    return {
        "quick": quick,
        "runs": len(rows),
        "status_counts": {s: sum(1 for r in rows if r["status"] == s)
                          for s in sorted({r["status"] for r in rows})},
        "total_time_s": sum(r.get("time_s") or 0.0 for r in rows),
        "total_wall_s": sum(r.get("wall_s") or 0.0 for r in rows),
        "clock": study.study["clock"],
        "time_label": TIME_LABELS[study.study["clock"]],
        "threads": sorted({r["threads"] for r in rows}),
        "fits": series_fits(rows, study, quick),
        "stability": stability(rows),
        "density_cheapest": [{"target": t, "run": cheapest(density_ok, "density_rms", t)}
                             for t in study.findings["density_targets"]],
        "pareto": [density_ok[k] for k in front],
        "table1": table1_position(density_ok, refs[0] if refs else None),
        "integrators": integrator_costs(energy_ok, study.findings["energy_targets"]),
        "breathing_runs": len(breathing_ok),
        "breathing_cheapest": [{"target": t, "run": cheapest(breathing_ok, "breathing_error", t)}
                               for t in study.findings["breathing_targets"]],
        "breathing_pareto": [breathing_ok[k] for k in
                             pareto_front([(r["time_s"], r["breathing_error"]) for r in breathing_ok])],
        "affine": affine_runs(affine_ok),
        "relax": {k: study.relax[k] for k in ("nu", "t_end", "dt", "courant", "settled_kinetic")},
        "energy_time": study.undamped["t_end"],
        "unstable_error": study.undamped["unstable_error"],
    }


# -- as text ---------------------------------------------------------------------

def _group_text(group):
    return ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in group.items())


def describe_config(row):
    """A run's configuration in a few words: 'N 4000, h 0.2 (eta 1.59), wendland_c4, leapfrog C 0.3'."""
    dt = f"C {row['courant']:g}" if row["dt"] == "auto" else f"dt {row['dt']:g}"
    text = (f"N {row['N']}, h {row['h']:.3g} (eta {row['eta']:.3g}), {row['kernel']}, "
            f"{row['integrator']} {dt}")
    if row.get("viscosity"):
        text += f", viscosity alpha {row['viscosity']:g}"
    if row.get("smoothing") == "adaptive":
        text = text.replace(f"h {row['h']:.3g} (eta {row['eta']:.3g})", f"adaptive h (eta {row['adaptive_eta']:g})")
    if row.get("distribution", "ball") != "ball":
        text += ", random profile sample" if row["distribution"] == "profile" else ", lattice start"
    if row["kind"] == "density":
        text += f", nu {row['nu']:g} to t {row['t_end']:g}"
    return text


def cheapest_table(findings):
    """The Markdown table of the cheapest settled runs reaching each density target."""
    lines = ["| rms density error ≤ | cheapest run | time s | pair terms | rms % | max % |",
             "| --- | --- | --- | --- | --- | --- |"]
    for entry in findings["density_cheapest"]:
        r = entry["run"]
        if r is None:
            lines.append(f"| {100 * entry['target']:g} % | none of the runs | | | | |")
            continue
        lines.append(f"| {100 * entry['target']:g} % | {describe_config(r)} | {r['time_s']:.3g} | "
                     f"{r['pairs']:.3g} | {100 * r['density_rms']:.2f} | {100 * r['density_max']:.2f} |")
    t1 = findings["table1"]
    if t1 is not None:
        r = t1["reference"]
        lines.append(f"| Table 1 as the sheet runs it | {describe_config(r)} | {r['time_s']:.3g} | "
                     f"{r['pairs']:.3g} | {100 * r['density_rms']:.2f} | {100 * r['density_max']:.2f} |")
    return "\n".join(lines)


def findings_markdown(findings, study, quick=False):
    relax = findings["relax"]
    dt = f"dt = auto, C = {relax['courant']:g}" if relax["dt"] == "auto" else f"dt = {relax['dt']:g}"
    lines = [f"# {study.title}{' (quick)' if quick else ''}: findings", "",
             (f"{findings['runs']} runs ({', '.join(f'{n} {s}' for s, n in findings['status_counts'].items())}); "
              f"their time loops took {findings['total_time_s']:.0f} s of {findings['clock']} time in all "
              f"({findings['total_wall_s']:.0f} s wall-clock, one run on {', '.join(map(str, findings['threads']))} "
              "numba thread(s) at a time per process)."),
             (f"Density runs: the star relaxed with nu = {relax['nu']:g} to t = {relax['t_end']:g} "
              f"(unless a series says otherwise; {dt}), settled when E_kin < "
              f"{relax['settled_kinetic']:g} E. Energy runs: nu = 0, "
              f"|E(t) - E(0)|/|E(0)| at t = {findings['energy_time']:g}; unstable when the watchdog "
              f"stopped the run or |dE/E| ≥ {findings['unstable_error']:g}."), ""]
    lines += ["## Convergence orders (fitted slopes)", ""]
    for f in findings["fits"]:
        what = {"energy": "energy error", "breathing": "breathing error"}.get(f["kind"], "rms density error")
        group = _group_text(f["group"])
        order = "no fit (fewer than two ok points)" if f["order"] is None else f"order {f['order']:.2f}"
        lines.append(f"- {what} in {f['axis']}, series '{f['series']}'{' (' + group + ')' if group else ''}: "
                     f"{order} over {f['axis']} = {min(f['x']):g} … {max(f['x']):g} "
                     f"({f['points']} runs)" if f["x"] else f"- {what} in {f['axis']}, series "
                     f"'{f['series']}'{' (' + group + ')' if group else ''}: no ok runs in the fit range")
    if findings["stability"]:
        lines += ["", "## Largest stable fixed time step", ""]
        for s in findings["stability"]:
            what = {"energy": "undamped", "breathing": "breathing mode"}.get(s["kind"], f"relaxation, nu {s['nu']:g}")
            ok = ("no dt ran ok" if s["largest_ok_dt"] is None
                  else f"ok up to dt = {s['largest_ok_dt']:g}")
            bad = ("none of the steps tried fails" if s["smallest_failed_dt"] is None
                   else f"fails from dt = {s['smallest_failed_dt']:g}")
            lines.append(f"- {s['integrator']}, {s['kernel']}, N {s['N']}, h {s['h']:g} ({what}): "
                         f"{ok}; {bad}")
    lines += ["", "## Cheapest runs reaching a density error", "", cheapest_table(findings), ""]
    t1 = findings["table1"]
    if t1 is not None:
        r = t1["reference"]
        lines += ["## Where Table 1 sits", "",
                  (f"Table 1 as the sheet runs it ({describe_config(r)}, status {r['status']}) takes "
                   f"{r['time_s']:.3g} s for an rms density error of {100 * r['density_rms']:.2f} %. "
                   f"{t1['dominated_by']} of the {t1['settled_runs']} settled runs are both faster and "
                   "more accurate.")]
        if t1["same_time_best"] is not None:
            b = t1["same_time_best"]
            lines.append(f"The same time buys {100 * b['density_rms']:.2f} % ({t1['error_factor']:.1f}x "
                         f"smaller) in {b['time_s']:.3g} s: {describe_config(b)}.")
        if t1["same_error_cheapest"] is not None:
            c = t1["same_error_cheapest"]
            lines.append(f"Its error costs only {c['time_s']:.3g} s ({t1['time_factor']:.0f}x less): "
                         f"{describe_config(c)}, {100 * c['density_rms']:.2f} %.")
        lines.append("")
    lines += ["## Pareto front: density error against time", "",
              "| time s | rms % | max % | run |", "| --- | --- | --- | --- |"]
    lines += [f"| {r['time_s']:.3g} | {100 * r['density_rms']:.2f} | {100 * r['density_max']:.2f} | "
              f"{describe_config(r)} |" for r in findings["pareto"]]
    lines += ["", "## Cheapest integrator for an energy error", ""]
    for entry in findings["integrators"]:
        if not entry["cheapest"]:
            lines.append(f"- |dE/E| ≤ {entry['target']:g}: no run reaches it")
            continue
        parts = [f"{name} {r['time_s']:.3g} s ({r['kernel']}, "
                 + (f"C {r['courant']:g}" if r["dt"] == "auto" else f"dt {r['dt']:g}") + ")"
                 for name, r in sorted(entry["cheapest"].items(), key=lambda kv: kv[1]["time_s"])]
        lines.append(f"- |dE/E| ≤ {entry['target']:g}: {'; '.join(parts)} → {entry['winner']}")
    wins = [f"{e['target']:g}" for e in findings["integrators"] if e["winner"] == "yoshida4"]
    if any("yoshida4" in e["cheapest"] for e in findings["integrators"]):
        verdict = (f"earns its place: it is the cheapest integrator for |dE/E| ≤ {', '.join(wins)}"
                   if wins else "does not earn its place here: another integrator is cheaper "
                   "for every energy target")
        lines += ["", f"yoshida4 {verdict}."]
    lines += breathing_markdown(findings)
    lines += affine_markdown(findings)
    return "\n".join(lines) + "\n"


def breathing_markdown(findings):
    """The breathing runs' section: the cheapest run to each error and the Pareto front
    of max |R/R0 - ODE| against time (no lines when the study has no breathing runs)."""
    if not findings.get("breathing_runs"):
        return []
    lines = ["", "## Breathing mode: dynamic error against time", "",
             (f"{findings['breathing_runs']} breathing runs (the built-in breathing scene: the analytic "
              "profile stretched by 1.15, at rest, nu = 0, four periods), scored by max |R(t)/R0 − ODE| "
              "over the run."), "",
             "| max \\|R/R0 − ODE\\| ≤ | cheapest run | time s | error % |", "| --- | --- | --- | --- |"]
    for entry in findings["breathing_cheapest"]:
        r = entry["run"]
        lines.append(f"| {100 * entry['target']:g} % | none of the runs | | |" if r is None else
                     f"| {100 * entry['target']:g} % | {describe_config(r)} | {r['time_s']:.3g} | "
                     f"{100 * r['breathing_error']:.2f} |")
    lines += ["", "Pareto front:", "", "| time s | max \\|R/R0 − ODE\\| % | \\|dE/E\\| | run |",
              "| --- | --- | --- | --- |"]
    lines += [f"| {r['time_s']:.3g} | {100 * r['breathing_error']:.2f} | {r['energy_error']:.2e} | "
              f"{describe_config(r)} |" for r in findings["breathing_pareto"]]
    return lines


def affine_markdown(findings):
    """The affine runs' section: each run's error against the exact ODE (max over the run
    and at its end), and a line saying what adaptive h and the viscosity's switch do to
    it (no lines when the study has no affine runs)."""
    runs = findings.get("affine")
    if not runs:
        return []
    lines = ["", "## Affine quadrupole: I(t) against the exact ODE", "",
             ("The built-in quadrupole scene (its lattice mapped by A(0) = diag(1.1, 1/√1.1, 1/√1.1), at rest, "
              "nu = 0), scored by the largest relative eigenvalue error of the second moment I(t) against the "
              "affine ODE's (docs/affine.md)."), "",
             "| series | N | smoothing | viscosity | max error % | error at t_end % | time s |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {e['series']} | {e['N']} | {e['smoothing']} h | {e['viscosity']} | {100 * e['max_error']:.2f} | "
              f"{100 * e['end_error']:.2f} | {e['time_s']:.3g} |" for e in runs]
    lines.append("")
    for e in runs:
        if e["fixed_over_adaptive"] is not None and e["viscosity"] == "no viscosity":
            lines.append(f"- {e['series']}, N {e['N']}, no viscosity: fixed h's error is "
                         f"{e['fixed_over_adaptive']:.2f}x adaptive h's (max over t <= {e['t_end']:g}).")
    groups = {}
    for e in runs:
        if e["end_over_inviscid"] is not None:
            groups.setdefault((e["series"], e["N"], e["smoothing"], e["t_end"]), []).append(e)
    for (series, N, smoothing, t_end), sel in groups.items():
        parts = [f"{e['end_over_inviscid']:.2f}x with {e['viscosity'].removeprefix('viscosity ')}" for e in sel]
        lines.append(f"- {series}, N {N}, {smoothing} h: the viscosity takes the error at t = {t_end:g} to "
                     f"{', '.join(parts)}, of the inviscid run's.")
    return lines
