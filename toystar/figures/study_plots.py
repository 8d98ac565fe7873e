"""Figures of a study: the Pareto plot (density error against run time, Table 1
marked), the integrators' energy error against time step and run time, the
density error's convergence in h and N, and the breathing mode's error against run
time and N."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator

from toystar.io.particles import atomic_write

KERNEL_MARKERS = {"cubic_spline": "o", "wendland_c2": "s", "wendland_c4": "D"}
INTEGRATOR_COLOURS = {"euler": "tab:red", "leapfrog": "tab:blue", "yoshida4": "tab:green"}
KERNEL_STYLES = {"cubic_spline": "-", "wendland_c2": "--", "wendland_c4": ":"}
# the Pareto plot's kernels by fill (its markers name the series): full, open, half
KERNEL_FILLS = {"cubic_spline": "full", "wendland_c2": "none", "wendland_c4": "top"}
# a colour and a marker for each series, so no two series look alike even past
# matplotlib's 10-colour cycle (the default study's density figure has 11)
# (grey last: the legends' kernel fills and the unsettled runs are grey)
SERIES_COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                  "tab:pink", "teal", "tab:olive", "tab:cyan", "navy", "darkgoldenrod", "magenta",
                  "tab:gray"]
SERIES_MARKERS = ["o", "s", "D", "^", "v", "<", ">", "p", "h", "P", "X", "d", "8", "H"]


def series_styles(names):
    """{name: (colour, marker)}: each series its own colour and its own marker."""
    return {n: (SERIES_COLOURS[k % len(SERIES_COLOURS)], SERIES_MARKERS[k % len(SERIES_MARKERS)])
            for k, n in enumerate(names)}



def _front_and_targets(ax, front, error_key, targets, x_max):
    """The Pareto front (error `error_key` against time) as a step line out to x_max,
    and each target error as a dotted line labelled at the right."""
    if front:
        xs = [r["time_s"] for r in front]
        ys = [100 * r[error_key] for r in front]
        ax.step(xs + [x_max], ys + [ys[-1]], where="post", color="k", lw=1.2, label="Pareto front")
    for target in targets:
        ax.axhline(100 * target["target"], color="0.7", lw=0.8, ls=":", zorder=0)
        # (clipped as its line is: a target below every run's error is off the axes, and
        # its label outside them would leave tight_layout no room)
        ax.text(x_max, 100 * target["target"], f"target {100 * target['target']:g} % ", fontsize=7,
                ha="right", va="bottom", color="0.45", clip_on=True)
    if targets:
        ax.plot([], [], color="0.7", lw=0.8, ls=":", label="error targets (cheapest run\nto each: findings.md)")

def _legend(ax, **options):
    """The axes' legend, where something on them has a label: a series with no run to
    draw (a study of one series draws every other figure empty) gets none, rather than
    matplotlib's warning that there is nothing to put in it."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**options)


def _save(fig, path):
    fig.tight_layout()
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def _plain_number(v, _=None):
    """A tick label without exponents: 0.05, 2, 500, and 20k for 20000 (five digits and
    more collide on a log axis)."""
    return f"{v / 1000:g}k" if v >= 10_000 else f"{v:g}"


def _log_axes(ax):
    """Log scales on both axes, ticks labelled plainly: at 1, 2, 3, 5 x 10^k within
    about a decade, at 1, 2, 5 x 10^k over a few, at each decade over more."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
        decades = np.log10(hi / lo)
        if decades <= 0.5:  # within half a decade 1, 2, 3, 5 x 10^k leave one or two ticks
            axis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
            axis.set_minor_locator(NullLocator())
        else:
            subs = ((1.0, 1.5, 2.0, 3.0, 5.0, 7.0) if decades <= 1.2 else (1.0, 2.0, 5.0) if decades <= 2
                    else (1.0, 3.0) if decades <= 3.5 else (1.0,))
            axis.set_major_locator(LogLocator(subs=subs, numticks=40))
        axis.set_major_formatter(FuncFormatter(_plain_number))
        axis.set_minor_formatter(NullFormatter())


def _first_series(row):
    return row["series"].split(" | ")[0]


def pareto_plot(path, rows, findings):
    """rms density error against run time: every settled run (colour: its series,
    marker: its kernel), the Pareto front, the targets, and Table 1's run."""
    # (a run without a density error, N = 1, has no place on the axes)
    density = [r for r in rows if r["kind"] == "density" and r.get("time_s") is not None
               and math.isfinite(r.get("density_rms", math.nan))]
    fig, ax = plt.subplots(figsize=(7.2, 5.0), dpi=100)
    if not density:
        ax.text(0.5, 0.5, "no density runs", ha="center", transform=ax.transAxes)
        _save(fig, path)
        return
    names = list(dict.fromkeys(_first_series(r) for r in density if not r["reference"]))
    styles = series_styles(names)
    for name in names:
        colour, marker = styles[name]
        for kernel, fill in KERNEL_FILLS.items():
            sel = [r for r in density if _first_series(r) == name and r["kernel"] == kernel
                   and r["status"] == "ok" and not r["reference"]]
            if sel:
                ax.plot([r["time_s"] for r in sel], [100 * r["density_rms"] for r in sel], marker, ls="none",
                        ms=5, color=colour, fillstyle=fill, mfc=colour if fill != "none" else "white",
                        mfcalt="white", mew=1.0, alpha=0.85)
        ax.plot([], [], marker, ls="none", ms=5, color=colour, label=name)
    bad = [r for r in density if r["status"] != "ok" and not r["reference"]]
    if bad:
        ax.scatter([r["time_s"] for r in bad], [100 * r["density_rms"] for r in bad], s=24,
                   marker="x", color="0.6", lw=1, label="not settled (still moving)")
    x_max = max(r["time_s"] for r in density) * 1.5
    _front_and_targets(ax, findings["pareto"], "density_rms", findings["density_cheapest"], x_max)
    t1 = findings["table1"]
    if t1 is not None:
        r = t1["reference"]
        ax.scatter([r["time_s"]], [100 * r["density_rms"]], marker="*", s=300, color="gold",
                   edgecolor="k", lw=0.8, zorder=5, label="Table 1 as the sheet runs it")
        ax.annotate(f"Table 1: {100 * r['density_rms']:.1f} % in {r['time_s']:.2g} s",
                    xy=(r["time_s"], 100 * r["density_rms"]), xytext=(0, 12),
                    textcoords="offset points", ha="center", fontsize=8)
        ax.axvline(r["time_s"], color="goldenrod", lw=0.9, ls="--", zorder=0)
        best = t1["same_time_best"]
        if best is not None:
            ax.annotate(f"best in Table 1's time:\n{100 * best['density_rms']:.2f} % "
                        f"({t1['error_factor']:.0f}x smaller)",
                        xy=(best["time_s"], 100 * best["density_rms"]),
                        xytext=(best["time_s"] * 2.5, 100 * best["density_rms"] * 0.8), fontsize=8,
                        ha="left", va="top", arrowprops={"arrowstyle": "->", "lw": 0.8, "color": "0.3"})
    for kernel, fill in KERNEL_FILLS.items():
        if any(r["kernel"] == kernel for r in density):
            ax.plot([], [], "o", ls="none", ms=5, color="0.3", fillstyle=fill, mfcalt="white",
                    mfc="0.3" if fill != "none" else "white", label=f"fill: {kernel.replace('_', ' ')}")
    _log_axes(ax)
    ax.set_xlim(right=x_max)
    ax.set_ylim(bottom=0.6 * min(100 * r["density_rms"] for r in density))
    ax.set_xlabel(findings["time_label"])
    ax.set_ylabel("rms density error, r < 0.8 R [% of ρ(0)]")
    relax = findings["relax"]
    ax.set_title(f"What accuracy costs: the relaxed star (ν = {relax['nu']:g} to t = {relax['t_end']:g})",
                 fontsize=11)
    ax.grid(True, which="major", color="0.92", lw=0.6)
    _legend(ax, fontsize=7.5, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    _save(fig, path)


def _fit_label(findings, kind, series, group):
    for f in findings["fits"]:
        if f["kind"] == kind and f["series"] == series and f["group"] == group and f["order"] is not None:
            return f" (order {f['order']:.2f})"
    return ""


def energy_plot(path, rows, findings):
    """Left: |dE/E| against fixed dt for each integrator and kernel, with the fitted
    orders. Right (REBOUND style): |dE/E| against run time, every run faint and, bold,
    each integrator's cheapest way to each error (its Pareto front over dt, C, kernel)."""
    energy = [r for r in rows if r["kind"] == "energy" and r.get("time_s") is not None]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11.0, 4.4), dpi=100)
    lines = sorted({(r["integrator"], r["kernel"]) for r in energy},
                   key=lambda k: (list(INTEGRATOR_COLOURS).index(k[0]), list(KERNEL_MARKERS).index(k[1])))
    for integ, kernel in lines:
        colour, style, marker = INTEGRATOR_COLOURS[integ], KERNEL_STYLES[kernel], KERNEL_MARKERS[kernel]
        sel = sorted((r for r in energy if r["integrator"] == integ and r["kernel"] == kernel
                      and r["dt"] != "auto"), key=lambda r: r["dt"])
        if not sel:
            continue
        series = _first_series(sel[0])
        group = {k: v for k, v in (("integrator", integ), ("kernel", kernel))
                 if any(f["series"] == series and k in f["group"] for f in findings["fits"])}
        ok = [r for r in sel if r["status"] == "ok"]
        left.plot([r["dt"] for r in sel], [r["energy_error"] for r in sel], style, color=colour,
                  lw=1.0, alpha=0.6)
        left.plot([r["dt"] for r in ok], [r["energy_error"] for r in ok], marker, ls=style, lw=1.0,
                  color=colour, ms=4, mfc="white" if kernel != "cubic_spline" else colour,
                  label=f"{integ}, {kernel.replace('_', ' ')}{_fit_label(findings, 'energy', series, group)}")
    bad = [r for r in energy if r["status"] != "ok" and r["dt"] != "auto"]
    if bad:
        left.plot([r["dt"] for r in bad], [min(r["energy_error"], 10.0) for r in bad], "x", color="k",
                  ms=7, label=f"unstable (|dE/E| ≥ {findings['unstable_error']:g} or blown up)")
    from toystar.analysis.study_findings import pareto_front
    for integ, colour in INTEGRATOR_COLOURS.items():
        ok = [r for r in energy if r["integrator"] == integ and r["status"] == "ok"]
        if not ok:
            continue
        right.scatter([r["time_s"] for r in ok], [r["energy_error"] for r in ok], s=12, color=colour,
                      alpha=0.35, lw=0)
        front = [ok[k] for k in pareto_front([(r["time_s"], r["energy_error"]) for r in ok])]
        right.plot([r["time_s"] for r in front], [r["energy_error"] for r in front], "o-", color=colour,
                   ms=4, lw=1.4, label=f"{integ}: cheapest for each error")
    _log_axes(left)
    left.set_xlabel("fixed time step dt [code units]")
    left.set_ylabel(f"|E(t) − E(0)| / |E(0)| at t = {findings['energy_time']:g}")
    left.set_title("Undamped star: energy error against dt", fontsize=11)
    _legend(left, fontsize=7, frameon=False)
    left.grid(True, color="0.92", lw=0.6)
    _log_axes(right)
    right.set_xlabel(findings["time_label"])
    right.set_ylabel("|E(t) − E(0)| / |E(0)|")
    right.set_title("… and against run time (all dt, C and kernels)", fontsize=11)
    _legend(right, fontsize=7.5, frameon=False)
    right.grid(True, color="0.92", lw=0.6)
    _save(fig, path)


def convergence_plot(path, rows, findings):
    """rms density error of the settled runs against h (left) and N (right), for each
    density series fitted in h or N, with the fitted slope drawn over its range."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11.0, 7.4), dpi=100)
    fits = [f for f in findings["fits"] if f["kind"] == "density"]
    drawn = set()
    styles = series_styles(range(len(fits)))
    for k, f in enumerate(fits):
        colour, marker = styles[k]
        members = sorted((r for r in rows if r["kind"] == "density" and r["status"] == "ok"
                          and f["series"] in r["series"].split(" | ")
                          and all(r[g] == v for g, v in f["group"].items())),
                         key=lambda r: r[f["axis"]])
        label = f["series"] + (" (" + ", ".join(f"{g} {v}" for g, v in f["group"].items()) + ")"
                               if f["group"] else "")
        for ax, axis in ((left, "h"), (right, "N")):
            if (f["series"], label, axis) in drawn or len({r[axis] for r in members}) < 2:
                continue
            drawn.add((f["series"], label, axis))
            ax.plot([r[axis] for r in members], [100 * r["density_rms"] for r in members], marker + "-",
                    color=colour, ms=4, lw=1.0, label=label)
        if f["order"] is not None and f["axis"] in ("h", "N"):
            ax = left if f["axis"] == "h" else right
            x = np.array([min(f["x"]), max(f["x"])])
            c = np.exp(np.mean(np.log(f["y"])) - f["order"] * np.mean(np.log(f["x"])))
            ax.plot(x, 100 * c * x ** f["order"], color=colour, lw=3, alpha=0.3,
                    label=f"fit: order {f['order']:.2f} in {f['axis']}")
    # series that vary eta: for each kernel the best settled error at each N, i.e. what
    # letting the neighbour number grow with N buys
    for s_name in dict.fromkeys(r["series"].split(" | ")[0] for r in rows if r["kind"] == "density"):
        members = [r for r in rows if r["kind"] == "density" and r["status"] == "ok"
                   and s_name in r["series"].split(" | ")]
        etas_at_N = {}
        for r in members:
            etas_at_N.setdefault(r["N"], set()).add(r["eta"])
        if len(etas_at_N) < 2 or max(len(e) for e in etas_at_N.values()) < 2:
            continue  # eta is not an axis of this series (on "h fixed" it only follows N)
        for kernel, marker in KERNEL_MARKERS.items():
            best = {}
            for r in (r for r in members if r["kernel"] == kernel):
                if r["N"] not in best or r["density_rms"] < best[r["N"]]["density_rms"]:
                    best[r["N"]] = r
            if len(best) >= 2:
                Ns = sorted(best)
                right.plot(Ns, [100 * best[n]["density_rms"] for n in Ns], marker + "--", ms=4, lw=1.0,
                           color="0.35", mfc="white",
                           label=f"{s_name}: {kernel.replace('_', ' ')}, best eta at each N")
    for ax, axis in ((left, "smoothing length h [code units]"), (right, "number of particles N")):
        _log_axes(ax)
        ax.set_xlabel(axis)
        ax.set_ylabel("rms density error, r < 0.8 R [% of ρ(0)]")
        ax.grid(True, which="both", color="0.92", lw=0.5)
        # below the panels, off the data
        _legend(ax, fontsize=7, frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
    left.set_title("Density error against h", fontsize=11)
    right.set_title("… and against N", fontsize=11)
    _save(fig, path)


def breathing_plot(path, rows, findings):
    """Left: max |R/R0 - ODE| of every breathing run against its time (colour: its
    series, marker: its kernel), with the Pareto front and the targets. Right: the same
    error against N, one line per series (and kernel, smoothing, start)."""
    runs = [r for r in rows if r["kind"] == "breathing" and r.get("time_s") is not None]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11.0, 6.4), dpi=100)
    if not runs:
        for ax in (left, right):
            ax.text(0.5, 0.5, "no breathing runs", ha="center", transform=ax.transAxes)
        _save(fig, path)
        return
    ok = [r for r in runs if r["status"] == "ok"]
    names = list(dict.fromkeys(_first_series(r) for r in runs))
    styles = series_styles(names)
    for name in names:
        colour, marker = styles[name]
        for lattice in (False, True):
            sel = [r for r in ok if _first_series(r) == name and (r["distribution"] == "lattice") == lattice]
            if sel:
                left.plot([r["time_s"] for r in sel], [100 * r["breathing_error"] for r in sel], marker, ls="none",
                          ms=5.5, color=colour, mfc="white" if lattice else colour, mew=1.2)
                for r in sel:
                    left.annotate(f"{r['N']}", (r["time_s"], 100 * r["breathing_error"]), xytext=(3, 3),
                                  textcoords="offset points", fontsize=6.5, color="0.35")
        left.plot([], [], marker, ls="none", ms=5.5, color=colour, label=name)
    bad = [r for r in runs if r["status"] != "ok"]
    if bad:
        left.scatter([r["time_s"] for r in bad], [1.0] * len(bad), marker="x", color="0.5",
                     label="unstable (no finite error)")
    x_max = max(r["time_s"] for r in runs) * 1.5
    _front_and_targets(left, findings["breathing_pareto"], "breathing_error", findings["breathing_cheapest"], x_max)
    if any(r["distribution"] == "lattice" for r in runs):
        left.plot([], [], "o", ls="none", color="0.3", mfc="white", mew=1.2, label="open: lattice start")
    lines = {}
    for r in ok:
        key = (_first_series(r), r["kernel"], r["smoothing"], r["distribution"], r["dt"], r["integrator"])
        lines.setdefault(key, []).append(r)
    for (name, kernel, smoothing, distribution, _, _), sel in lines.items():
        sel.sort(key=lambda r: r["N"])
        label = f"{name}: {'adaptive' if smoothing == 'adaptive' else 'fixed'} h, {distribution}"
        if kernel != "cubic_spline":
            label += f", {kernel.replace('_', ' ')}"
        right.plot([r["N"] for r in sel], [100 * r["breathing_error"] for r in sel], styles[name][1],
                   ls="-" if smoothing == "adaptive" else "--", color=styles[name][0], ms=5, lw=1.2, mew=1.2,
                   mfc="white" if distribution == "lattice" else styles[name][0], label=label)
    _log_axes(left)
    left.set_xlim(right=x_max)
    left.set_xlabel(findings["time_label"])
    left.set_ylabel("max |R(t)/R0 − ODE| over four periods [% of R0]")
    left.set_title("Breathing mode (stretch 1.15, ν = 0): error against run time\n(numbers: N)", fontsize=10)
    left.grid(True, which="major", color="0.92", lw=0.6)
    # the legends below the panels, off the data
    _legend(left, fontsize=7, frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    _log_axes(right)
    right.set_xlabel("number of particles N")
    right.set_ylabel("max |R(t)/R0 − ODE| [% of R0]")
    right.set_title("… and against N\n(dashed: fixed h, solid: adaptive h, open: lattice start)", fontsize=10)
    right.grid(True, which="major", color="0.92", lw=0.6)
    _legend(right, fontsize=7, frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1)
    _save(fig, path)


# the affine runs' lines: colour the smoothing, line style the viscosity and its switch
SMOOTHING_COLOURS = {"fixed": "tab:red", "adaptive": "tab:blue"}
SWITCH_STYLES = {"none": "--", "balsara": ":", "cullen-dehnen": "-."}


def affine_plot(path, rows, findings):
    """I(t)'s largest relative eigenvalue error against the affine ODE over time, one line
    per affine run: colour its smoothing (fixed or adaptive h), line style its viscosity
    (solid: none; dashed: without a switch; dotted: Balsara's; dash-dotted: Cullen & Dehnen's)."""
    runs = sorted((r for r in rows if r["kind"] == "affine" and r["status"] == "ok" and r.get("affine_curve")),
                  key=lambda r: (r["smoothing"], r["viscosity"], r.get("switch", "none"), r["N"]))
    fig, ax = plt.subplots(figsize=(7.6, 5.2), dpi=100)
    if not runs:
        ax.text(0.5, 0.5, "no affine runs", ha="center", transform=ax.transAxes)
        _save(fig, path)
        return
    several_N = len({r["N"] for r in runs}) > 1
    for r in runs:
        switch = r.get("switch", "none")
        style = "-" if not r["viscosity"] else SWITCH_STYLES.get(switch, "-.")
        label = f"{r['smoothing']} h, " + ("no viscosity" if not r["viscosity"] else
                                          f"viscosity α = {r['viscosity']:g}, "
                                          + ("no switch" if switch == "none" else f"{switch} switch"))
        if several_N:
            label = f"N {r['N']}: " + label
        ax.plot(r["affine_t"], [100 * e for e in r["affine_curve"]], style,
                color=SMOOTHING_COLOURS.get(r["smoothing"], "0.3"), lw=1.4,
                label=f"{label} (max {100 * r['affine_error']:.2f} %)")
    ax.set_xlim(0.0, max(r["t_end"] for r in runs))
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time t [code units]")
    ax.set_ylabel("largest eigenvalue error of I(t) against the ODE [%]")
    first = runs[0]
    ax.set_title(f"Affine quadrupole (lattice start, N = {first['N']}, {first['kernel'].replace('_', ' ')}, "
                 f"dt = {first['dt']:g}): error against time", fontsize=10)
    ax.grid(True, color="0.92", lw=0.6)
    _legend(ax, fontsize=7.5, frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    _save(fig, path)
