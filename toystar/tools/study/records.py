"""What a study writes: each finished run's row (runs/NAME/row.json, its reuse key), the
study's own record of its folder (.toystar-study.json), and the tables."""

import csv
import json

from toystar.io.particles import atomic_write
from toystar.tools.study.schema import ROW_FIELDS

# The study's own record in its folder: the runs and the files it wrote there. --fresh
# removes only the rows it recorded, and a study.toml it did not write is never replaced.
RECORD = ".toystar-study.json"


def _read_record(outdir):
    try:
        record = json.loads((outdir / RECORD).read_text())
    except (OSError, ValueError):
        return {"runs": [], "files": []}
    if not isinstance(record, dict):
        return {"runs": [], "files": []}
    return {key: [x for x in record.get(key, []) if isinstance(x, str)] if isinstance(record.get(key), list) else []
            for key in ("runs", "files")}


def _write_record(outdir, record):
    _write_text(outdir / RECORD, json.dumps({"written_by": "toystar study", **record}, indent=1) + "\n")


def _run_key(spec, args):
    """What a run's row depends on: its values, the study's run settings, the code."""
    import hashlib

    from toystar.io.source import source_digest
    text = json.dumps({"values": spec.values, "kind": spec.kind, "settings": args, "code": source_digest()},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _saved_row(folder, key):
    """The row saved in folder/row.json for `key` (None: any key), or None."""
    try:
        saved = json.loads((folder / "row.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(saved, dict) or not isinstance(saved.get("row"), dict):
        return None
    return saved["row"] if key is None and isinstance(saved.get("key"), str) or saved.get("key") == key else None


def _save_row(folder, key, row):
    folder.mkdir(parents=True, exist_ok=True)
    _write_text(folder / "row.json", json.dumps({"key": key, "row": row}, indent=1) + "\n")


def _describe(row):
    if row["status"] == "unstable" and row.get("time_s") is None:
        return f"unstable ({row['note']})"
    text = f"{row['time_s']:.3g} s (wall {row['wall_s']:.3g} s), {row['status']}"
    if row["kind"] == "density":
        return text + f", rms {100 * row['density_rms']:.2f} %"
    if row["kind"] == "breathing":
        return text + f", max |R/R0 - ODE| {100 * row['breathing_error']:.2f} %"
    if row["kind"] == "affine":
        return text + f", I(t) within {100 * row['affine_error']:.2f} % of the affine ODE"
    return text + f", |dE/E| {row['energy_error']:.2e}"


def _write_text(path, text):
    with atomic_write(path) as tmp:
        tmp.write_text(text)


def _write_table_csv(path, rows):
    with atomic_write(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=ROW_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in ROW_FIELDS})


def _fmt(value, spec):
    return "" if value is None or value == "" else format(value, spec)


def results_markdown(rows):
    """Every run as a Markdown table, density runs first, then energy, breathing and affine runs."""
    lines = []
    for kind, title, cols in (
            ("density", "Density error of the relaxed star (r < 0.8 R)",
             ("| N | h | eta | kernel | gravity | smoothing | integrator | dt | nu | t_end | steps | time s | wall s | "
              "pairs | rms % | max % | bias % | status | series |")),
            ("energy", "Energy error of the undamped scene",
             ("| N | h | kernel | integrator | dt | t_end | steps | time s | wall s | pairs | |dE/E| | "
              "max |dE/E| | status | series |")),
            ("breathing", "Breathing mode: largest distance of R(t)/R0 from the ODE's",
             ("| N | h | kernel | smoothing | distribution | integrator | dt | t_end | steps | time s | wall s | "
              "pairs | max \\|R/R0 − ODE\\| % | smallest R/R0 | \\|dE/E\\| | status | series |")),
            ("affine", "Affine quadrupole: largest eigenvalue error of I(t) against the exact ODE",
             ("| N | h | kernel | smoothing | viscosity | switch | integrator | dt | t_end | steps | time s | wall s | "
              "pairs | max error % | error at t_end % | \\|dE/E\\| | status | series |"))):
        sel = [r for r in rows if r["kind"] == kind]
        if not sel:
            continue
        lines += [f"## {title}", "", cols, "|" + " --- |" * (cols.count("|") - cols.count("\\|") - 1)]
        for r in sel:
            dt = f"auto C={r['courant']:g}" if r["dt"] == "auto" else f"{r['dt']:g}"
            common = [f"{r['N']}", f"{r['h']:.4g}"]
            cost = [_fmt(r.get("steps"), "d"), _fmt(r.get("time_s"), ".3g"), _fmt(r.get("wall_s"), ".3g"),
                    _fmt(r.get("pairs"), ".3g")]
            if kind == "density":
                cells = common + [f"{r['eta']:.3g}", r["kernel"], r.get("gravity") or "linear",
                                  r.get("smoothing") or "fixed", r["integrator"],
                                  dt, f"{r['nu']:g}",
                                  f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("density_rms") and 100 * r["density_rms"], ".3g"),
                    _fmt(r.get("density_max") and 100 * r["density_max"], ".3g"),
                    _fmt(r.get("density_bias") and 100 * r["density_bias"], "+.3g")]
            elif kind == "breathing":
                smoothing = r.get("smoothing") or "fixed"
                if smoothing == "adaptive":
                    smoothing = f"adaptive (eta {r['adaptive_eta']:g})"
                cells = common + [r["kernel"], smoothing, r.get("distribution") or "ball", r["integrator"], dt,
                                  f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("breathing_error") and 100 * r["breathing_error"], ".3g"),
                    _fmt(r.get("breathing_min"), ".4f"), _fmt(r.get("energy_error"), ".2e")]
            elif kind == "affine":
                smoothing = r.get("smoothing") or "fixed"
                if smoothing == "adaptive":
                    smoothing = f"adaptive (eta {r['adaptive_eta']:g})"
                cells = common + [r["kernel"], smoothing, f"{r['viscosity']:g}", r.get("switch", "none"),
                                  r["integrator"], dt, f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("affine_error") and 100 * r["affine_error"], ".3g"),
                    _fmt(r.get("affine_end_error") and 100 * r["affine_end_error"], ".3g"),
                    _fmt(r.get("energy_error"), ".2e")]
            else:
                cells = common + [r["kernel"], r["integrator"], dt, f"{r['t_end']:g}"] + cost + [
                    _fmt(r.get("energy_error"), ".2e"), _fmt(r.get("energy_error_max"), ".2e")]
            cells += [r["status"], r["series"]]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)
