"""The lines that state a run's results from its summary.json: one text for the
command line's printout and the bundle's SUMMARY.txt."""


def density_error_line(summary):
    """'interior density error (r < 0.6): rms 3.77 %, max 12.16 % of ...', or None. A
    deformed star's is against the affine solution (|A^-1 x| < 0.6), or says that the
    undeformed profile it is against means nothing for it."""
    if "density_rms_error" not in summary:
        return None
    if "density_error_against" in summary:
        return (f"interior density error against the affine solution rho0(|A^-1 x|)/det A at t "
                f"(|A^-1 x| < {summary['density_error_radius']:g}): rms {100 * summary['density_rms_error']:.2f} %, "
                f"max {100 * summary['density_max_error']:.2f} % of its central density")
    return (f"interior density error (r < {summary['density_error_radius']:g}): "
            f"rms {100 * summary['density_rms_error']:.2f} %, "
            f"max {100 * summary['density_max_error']:.2f} % of the analytic central density"
            + (f" ({summary['affine_note']})" if "affine_note" in summary else ""))


def affine_line(summary):
    """'affine start: I(t)'s eigenvalues within 2.60 % of the ODE's (max over the run),
    principal axes within 1.2 deg, rotation +0.14 %', or None (no affine start)."""
    if "affine_max_eigenvalue_error" not in summary:
        return None
    parts = [f"affine start: I(t)'s eigenvalues within {100 * summary['affine_max_eigenvalue_error']:.3g} % "
             f"of the ODE's (max over the run)"]
    if summary.get("affine_max_axis_angle_degrees") is not None:
        parts.append(f"principal axes within {summary['affine_max_axis_angle_degrees']:.3g} deg")
    if summary.get("affine_rotation_error") is not None:
        parts.append(f"rotation angle {100 * summary['affine_rotation_error']:+.3g} %")
    return ", ".join(parts)


def energy_line(summary):
    """'energy: total 0.824 (kinetic 0.0115, internal 0.328, potential 0.485)': every
    term the scene's effects reported, in their order."""
    e = summary["energy"]
    terms = ", ".join(f"{key} {value:.4g}" for key, value in e.items() if key != "total")
    return f"energy: total {e['total']:.6g} ({terms})"


def lambda_line(summary):
    return None if summary.get("lambda") is None else f"lambda = {summary['lambda']:.15g}"


def run_printout(summary, outdir):
    """The summary `toystar run` prints: the run, where its time went, and its results."""
    lines = [f"scene {summary['scene']}: N = {summary['N']}, {summary['steps']} steps to "
             f"t = {summary['t']:g} with {summary['integrator']} (dt = {summary['dt']}"
             + (f", mean step used {summary['dt_used']:.4g}" if summary.get("dt_used") is not None
                and summary["dt_used"] != summary["dt"] else "") + ")",
             f"  effects: {', '.join(summary['effects']) or 'none'}",
             f"  wall time (time loop): {summary['compute_seconds']:.3f} s"]
    if summary.get("time_split"):
        lines.append("    of which " + ", ".join(f"{what} {seconds:.3f} s"
                                               for what, seconds in summary["time_split"].items()))
    if "set_up_seconds" in summary and "final_outputs_seconds" in summary:
        after = summary["final_outputs_seconds"]
        lines.append(f"  before the loop {summary['set_up_seconds']:.3f} s (the initial state and its first force, "
                     f"which loads the compiled loops, or compiles them on a first run)")
        lines.append(f"  final outputs {sum(after.values()):.3f} s: "
                     + ", ".join(f"{what} {seconds:.3f} s" for what, seconds in after.items())
                     + (" (the first figure imports matplotlib)" if len(after) > 1 else ""))
    lines += [f"  {line}" for line in (lambda_line(summary), density_error_line(summary),
                                                  affine_line(summary), energy_line(summary))
              if line is not None]
    lines.append(f"  outputs in {outdir}/")
    return "\n".join(lines)
