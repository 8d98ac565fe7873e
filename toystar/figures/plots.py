"""Figures: the radial density plot of the exercise sheet (from a run or any snapshot)
and the diagnostics time series of a run (diagnostics.png)."""

import numpy as np

# Figure objects without pyplot, which also loads its backend machinery at import (in
# every run's final outputs); they draw with Agg
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

from toystar.analysis.affine import deformed_density_error, undeformed
from toystar.analysis.diagnostics import density_error
from toystar.errors import InputError
from toystar.io.particles import atomic_write

# labels in plain Unicode, not mathtext: building matplotlib's mathtext parser costs
# more than drawing the figure

# the axes titles at a given height (matplotlib's own, 1.0 and the pad above): a title
# placed automatically makes matplotlib lay out the tick labels of the axes once more
# at each draw, to move the title above any at the top, and these axes have none there
TITLE_Y = 1.0

def radial_profile(r, rho, r_max, bins=30):
    """Mean density in equal radial bins on [0, r_max]: (bin centres, means), empty bins dropped."""
    edges = np.linspace(0.0, r_max, bins + 1)
    which = np.digitize(r, edges) - 1
    centres, means = [], []
    for b in range(bins):
        sel = which == b
        if np.any(sel):
            centres.append(0.5 * (edges[b] + edges[b + 1]))
            means.append(rho[sel].mean())
    return np.array(centres), np.array(means)


def radial_density_plot(path, x, m, rho, star, profile, time, title="toy star", error=None, deformation=None):
    """Each particle's density against its radius on [0, 2R], the binned mean
    profile, and the analytic equilibrium `profile` (physics.polytrope: the toy star's
    rho(r) = [lambda/(2K(1+n)) (R^2 - r^2)]^n, or the Lane-Emden star's), r measured
    from the profile's centre. deformation: A of a deformed (affine) star; its particles
    are drawn mapped back, at |A^-1 x| with rho det A, where the undeformed profile
    holds, never a spheroid against the sphere."""
    if deformation is not None:
        x, rho = undeformed(x, m, rho, np.asarray(deformation))
        title += " (ρ det A at |A⁻¹x|)"
    R = star["R"] if profile is None else profile.radius
    r = np.sqrt(np.sum((x - (0.0 if profile is None else profile.centre(x, m))) ** 2, axis=1))
    fig = Figure(figsize=(6.4, 4.4), dpi=110)
    ax = fig.subplots()
    ax.scatter(r, rho, s=4, alpha=0.35, color="tab:blue", lw=0, label=f"particles (N = {len(r)})")
    centres, means = radial_profile(r, rho, 2 * R)
    ax.plot(centres, means, "o-", ms=3.5, color="tab:orange", lw=1.2, label="binned mean")
    if profile is not None:
        grid = np.linspace(0.0, 2 * R, 400)
        ax.plot(grid, profile.density(grid), "k--", lw=1.5, label=profile.label)
    ax.set_xlim(0.0, 2 * R)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("r [code units]")
    ax.set_ylabel("ρ [code units]")
    note = f"t = {time:.4g}, n = {star['n']:g}, K = {star['K']:g}"
    if profile is not None:
        note += f", {profile.note}"
    if error is not None:
        note += f"\nrms error (r < 0.8R) = {100 * error:.2f} % of ρ(0)"
    ax.set_title(f"{title}: radial density", fontsize=11, y=TITLE_Y)
    ax.text(0.98, 0.97, note, transform=ax.transAxes, ha="right", va="top", fontsize=8.5)
    ax.legend(loc="lower left", fontsize=8.5, frameon=False)
    # fixed margins: tight_layout measures every label by drawing the figure once more
    fig.subplots_adjust(left=0.11, right=0.975, bottom=0.115, top=0.925)
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")


def snapshot_radial_plot(snapshot_path, path, deformation=None):
    """Redraw the radial density plot from a toystar snapshot (``toystar plot``);
    deformation: the star's A at the snapshot's time, for a deformed star
    (simulation.affine_start.deformation_at)."""
    from toystar.io.snapshots import load_snapshot

    snap = load_snapshot(snapshot_path)
    if snap.star is None:
        raise InputError(f"{snapshot_path}: no toystar parameters in the snapshot (Parameters group)")
    if "Density" not in snap:
        raise InputError(f"{snapshot_path}: no Density in PartType0: the run had no pressure effect")
    error, profile = None, snap.profile
    if profile is not None and deformation is not None:
        error, _ = deformed_density_error(snap["Coordinates"], snap["Masses"], snap["Density"], profile,
                                          np.asarray(deformation), 0.8 * profile.radius)
    elif profile is not None:
        error, _ = density_error(snap["Coordinates"], snap["Masses"], snap["Density"], profile,
                                 0.8 * profile.radius)
    title = str(snap.params.get("title", "toy star"))
    radial_density_plot(path, snap["Coordinates"], snap["Masses"], snap["Density"], snap.star, profile,
                        snap.time, title, error, deformation)
    return path


def energy_budget(t, e_total, e_kinetic, drag_rate):
    """The total energy a run should have if only the damping removes energy:
    E(t) = E(0) - integral_0^t 2 nu E_kin dt' (the damping a = -nu v dissipates
    sum_i m_i nu v_i^2 = 2 nu E_kin), integrated with the trapezoid rule on the samples."""
    loss = 2.0 * drag_rate * e_kinetic
    steps = 0.5 * (loss[1:] + loss[:-1]) * np.diff(t)
    return e_total[0] - np.concatenate(([0.0], np.cumsum(steps)))


def diagnostics_plot(path, diag, star, profile, drag_rate, title="toy star"):
    """Four panels over time: the energies with the energy budget of the damping and of
    the losses the effects book (viscosity's); the largest particle density against the
    analytic central density; the outer radius against R; the drift of the centre of
    mass and the total momentum (log scale)."""
    t = diag["t"]
    fig = Figure(figsize=(9.6, 6.6), dpi=100)
    axes = fig.subplots(2, 2, sharex=True)
    ax = axes[0, 0]
    terms = [name[2:] for name in diag if name.startswith("E_") and name != "E_total"] + ["total"]
    colours = dict(kinetic="tab:red", internal="tab:orange", potential="tab:blue", total="k",
                   lost_viscous="tab:cyan")
    for key in terms:  # whatever energies the scene's effects reported, and what they lost
        ax.plot(t, diag[f"E_{key}"], color=colours.get(key), lw=1.3 if key == "total" else 1.0, label=key)
    # what the effects booked as lost (viscosity's E_lost_viscous), beside the drag's integral
    lost = [name for name in diag if name.startswith("E_lost_")]
    if drag_rate > 0 or lost:
        budget = energy_budget(t, diag["E_total"], diag["E_kinetic"], drag_rate) - sum(diag[k] for k in lost)
        label = "E(0)" + (" − ∫ 2ν E_kin dt" if drag_rate > 0 else "") + "".join(f" − {k[2:]}" for k in lost)
        ax.plot(t, budget, ":", color="0.45", lw=2.0, label=label)
        scale = abs(diag["E_total"][0]) or 1.0
        worst = float(np.max(np.abs(diag["E_total"] - budget))) / scale
        ax.set_title(f"energies (max |E − budget| = {100 * worst:.2g} % of E(0))", fontsize=10, y=TITLE_Y)
    else:
        ax.set_title("energies", fontsize=10, y=TITLE_Y)
    ax.set_ylabel("energy [code units]")
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + 0.35 * (high - low))  # room for the legend above the curves
    ax.legend(fontsize=7.5, frameon=False, ncol=3, loc="upper center")

    ax = axes[0, 1]
    if np.all(np.isnan(diag["rho_max"])):
        ax.text(0.5, 0.5, "no density: the scene has no pressure effect", transform=ax.transAxes,
                ha="center", va="center", fontsize=9, color="0.4")
    else:
        ax.plot(t, diag["rho_max"], color="tab:blue", lw=1.1, label="max ρᵢ")
        if profile is not None:
            rho_c = profile.central_density
            ax.axhline(rho_c, color="k", ls="--", lw=1.0, label=f"analytic ρ(0) = {rho_c:.4g}")
        ax.legend(fontsize=8, frameon=False)
    ax.set_ylabel("ρ [code units]")
    ax.set_title("central density", fontsize=10, y=TITLE_Y)

    ax = axes[1, 0]
    ax.plot(t, diag["r_outer"], color="tab:green", lw=1.1, label="max |xᵢ − x_com|")
    R = star["R"] if profile is None else profile.radius
    ax.axhline(R, color="k", ls="--", lw=1.0, label=f"R = {R:.4g}")
    ax.set_ylabel("r [code units]")
    ax.set_xlabel("t [code units]")
    ax.legend(fontsize=8, frameon=False)
    ax.set_title("outer radius", fontsize=10, y=TITLE_Y)

    ax = axes[1, 1]
    com = np.sqrt(diag["com_x"] ** 2 + diag["com_y"] ** 2 + diag["com_z"] ** 2)
    mom = np.sqrt(diag["p_x"] ** 2 + diag["p_y"] ** 2 + diag["p_z"] ** 2)
    tiny = 1e-300  # log axes: exact zeros drawn at the bottom instead of dropped
    ax.semilogy(t, np.maximum(com, tiny), color="tab:purple", lw=1.0, label="|centre of mass|")
    ax.semilogy(t, np.maximum(mom, tiny), color="tab:brown", lw=1.0, label="|total momentum|")
    positive = np.concatenate((com[com > 0], mom[mom > 0]))
    if positive.size:
        ax.set_ylim(max(positive.min() / 3, 1e-18), positive.max() * 3)
    ax.yaxis.set_major_formatter(LogFormatter())  # "1e-05", not mathtext (see above)
    ax.set_ylabel("drift [code units]")
    ax.set_xlabel("t [code units]")
    ax.legend(fontsize=8, frameon=False)
    ax.set_title("centre of mass and momentum", fontsize=10, y=TITLE_Y)

    fig.suptitle(f"{title}: diagnostics over time", fontsize=11)
    fig.subplots_adjust(left=0.075, right=0.985, bottom=0.08, top=0.9, hspace=0.22, wspace=0.26)
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")
