"""The lines that state a run's results from its summary.json: one text for the
command line's printout and the bundle's SUMMARY.txt."""


def density_error_line(summary):
    """'interior density error (r < 0.6): rms 3.77 %, max 12.16 % of ...', or None."""
    if "density_rms_error" not in summary:
        return None
    return (f"interior density error (r < {summary['density_error_radius']:g}): "
            f"rms {100 * summary['density_rms_error']:.2f} %, "
            f"max {100 * summary['density_max_error']:.2f} % of the analytic central density")


def energy_line(summary):
    """'energy: total 0.824 (kinetic 0.0115, internal 0.328, potential 0.485)': every
    term the scene's effects reported, in their order."""
    e = summary["energy"]
    terms = ", ".join(f"{key} {value:.4g}" for key, value in e.items() if key != "total")
    return f"energy: total {e['total']:.6g} ({terms})"


def lambda_line(summary):
    return None if summary.get("lambda") is None else f"lambda = {summary['lambda']:.15g}"
