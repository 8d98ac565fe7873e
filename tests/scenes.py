"""Scene dicts for tests: the sheet's production run and small variations."""

import copy

TABLE_1 = {
    "title": "toystar",
    "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
    "initial": {"N": 1000, "seed": 42},
    "time": {"t_end": 20.0, "dt": 0.01, "integrator": "leapfrog"},
    "output": {"dir": "output", "snapshot_interval": 1.0, "plot": False},
    "effects": {"pressure": {"h": 0.2, "kernel": "cubic_spline"},
                "linear_gravity": {"lambda": "auto"}, "damping": {"nu": 0.1}},
}


def scene(**changes):
    """TABLE_1 with changes given as section={key: value} (None removes the key);
    effects={...} replaces the whole effects table."""
    s = copy.deepcopy(TABLE_1)
    for section, values in changes.items():
        if values is None:
            s.pop(section, None)
            continue
        if not isinstance(values, dict) or section == "effects":
            s[section] = values
            continue
        target = s.setdefault(section, {})
        for k, v in values.items():
            if v is None:
                target.pop(k, None)
            else:
                target[k] = v
    return s


from pathlib import Path  # noqa: E402

ROOT_PARAMS = Path(__file__).resolve().parent.parent / "params.toml"
