"""Scene dicts for tests: the sheet's production run and small variations."""

import copy

from toystar.simulation.scene import table_1


def _table_1():
    """Table 1 from its one source (the built-in toystar scene), with the mk_ini ball
    drawn in memory instead of read from a file, and no figures."""
    t = table_1()
    t["initial"] = {"N": t["initial"]["N"], "seed": t["initial"]["seed"]}
    t["output"]["plot"] = False
    t.pop("description", None)
    return t


TABLE_1 = _table_1()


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


def assert_resume_from_snapshot_is_bit_for_bit(full, folder, part, last):
    """Copy the finished run `folder` (its Run `full`) to `part`, cut as a kill right after
    snapshot file `last` leaves it (later snapshots and the final outputs gone), resume
    it, and assert the resumed state equals the uninterrupted one bit for bit."""
    import shutil

    import numpy as np

    from toystar.simulation.driver import resume_run

    shutil.copytree(folder, part)
    for p in sorted(part.glob("snapshot_*.hdf5")):
        if p.name > last:
            p.unlink()
    for name in ("final.hdf5", "final.dat", "summary.json"):
        (part / name).unlink()
    resumed = resume_run(part)
    assert resumed.state.step == full.state.step
    for name in ("x", "v", "a", "h"):
        assert np.array_equal(getattr(resumed.state, name), getattr(full.state, name)), name
    assert np.array_equal(resumed.state.fields["density"], full.state.fields["density"])
