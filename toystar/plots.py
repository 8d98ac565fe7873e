"""Figures: the radial density plot of the exercise sheet and the diagnostics time series."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toystar.particles import atomic_write  # noqa: E402
from toystar.polytrope import analytic_density  # noqa: E402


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


def radial_density_plot(path, x, rho, star, lam, time, title="toy star", error=None):
    """Each particle's density against its radius on [0, 2R], the binned mean
    profile, and the analytic equilibrium rho(r) = [lambda/(2K(1+n)) (R^2 - r^2)]^n."""
    R = star["R"]
    r = np.sqrt(np.sum(x ** 2, axis=1))
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    ax.scatter(r, rho, s=4, alpha=0.35, color="tab:blue", lw=0, label=f"particles (N = {len(r)})")
    centres, means = radial_profile(r, rho, 2 * R)
    ax.plot(centres, means, "o-", ms=3.5, color="tab:orange", lw=1.2, label="binned mean")
    grid = np.linspace(0.0, 2 * R, 400)
    ax.plot(grid, analytic_density(grid, star["M"], R, star["K"], star["n"], lam), "k--", lw=1.5,
            label=r"analytic $[\lambda(R^2-r^2)/(2K(1+n))]^n$")
    ax.set_xlim(0.0, 2 * R)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("r")
    ax.set_ylabel(r"$\rho$")
    note = f"t = {time:.4g}, n = {star['n']:g}, K = {star['K']:g}, λ = {lam:.6g}"
    if error is not None:
        note += f"\nrms error (r < 0.8R) = {100 * error:.2f} % of ρ(0)"
    ax.set_title(f"{title}: radial density", fontsize=11)
    ax.text(0.98, 0.97, note, transform=ax.transAxes, ha="right", va="top", fontsize=8.5)
    ax.legend(loc="lower left", fontsize=8.5, frameon=False)
    fig.tight_layout()
    with atomic_write(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
