"""The study file: its schema (the series, axes and settings a study may give), its
reading and checking (:func:`load_study`), and its expansion into runs (:func:`expand`),
each a Table 1 scene with the run's values (:class:`RunSpec`)."""

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from toystar.effects.switches import REGISTRY as SWITCHES
from toystar.errors import ConfigError
from toystar.integrators import INTEGRATORS
from toystar.physics import KERNELS
from toystar.schema import Param, non_negative, one_of, positive, read_table
from toystar.simulation.scene import (
    apply_overrides,
    dump_toml,
    load_scene,
    parse_scene,
    read_toml,
    recorded_text,
    table_1,
)

# The sheet's Table 1 (the built-in toystar scene): every run starts from it.
_T1 = table_1()
TABLE_1_STAR = _T1["star"]
TABLE_1 = {"N": _T1["initial"]["N"], "h": _T1["effects"]["pressure"]["h"],
           "kernel": _T1["effects"]["pressure"]["kernel"], "integrator": _T1["time"]["integrator"],
           "dt": _T1["time"]["dt"], "courant": _T1["time"]["courant"], "nu": _T1["effects"]["damping"]["nu"],
           "t_end": _T1["time"]["t_end"], "gravity": "linear", "smoothing": "fixed",
           "viscosity": 0.0, "switch": "none", "adaptive_eta": 2.2, "distribution": "ball"}
# The built-in breathing scene: the [[breathing]] runs' start, duration and step.
_BREATHING = load_scene("breathing").raw
BREATHING = {"t_end": _BREATHING["time"]["t_end"], "dt": _BREATHING["time"]["dt"],
             "distribution": _BREATHING["initial"]["distribution"], "stretch": _BREATHING["initial"]["stretch"]}
assert _BREATHING["star"] == TABLE_1_STAR, "the breathing scene's star is Table 1's"
# The built-in quadrupole scene: the [[affine]] runs' start (its lattice mapped by A(0)), step and
# Wendland C4 kernel; I(t) against the exact affine ODE (docs/affine.md).
_QUADRUPOLE = load_scene("quadrupole").raw
AFFINE = {"t_end": _QUADRUPOLE["time"]["t_end"], "dt": _QUADRUPOLE["time"]["dt"],
          "distribution": _QUADRUPOLE["initial"]["distribution"], "deform": _QUADRUPOLE["initial"]["deform"],
          "kernel": _QUADRUPOLE["effects"]["pressure"]["kernel"],
          "adaptive_eta": _QUADRUPOLE["effects"]["pressure"]["eta"]}
assert _QUADRUPOLE["star"] == TABLE_1_STAR, "the quadrupole scene's star is Table 1's"

STUDY = {
    "seed": Param("int", 42, "random seed of the initial ball", non_negative),
    "N0": Param("int", 1000, 'reference N of h = "scaled"', positive),
    "h0": Param("float", 0.2, 'h at N0 of h = "scaled"', positive),
    "repeats": Param("int", 3, "runs of a short configuration; its wall time is the best", positive),
    "clock": Param("str", "cpu", 'the time a run costs: "cpu" (its CPU time: on one numba '
                   'thread, the wall time it takes on an idle core, whatever else the machine '
                   'runs) or "wall" (wall-clock time)', one_of("cpu", "wall")),
    "repeat_below": Param("float", 1.0, "a run whose time loop took less than this many seconds "
                          "is repeated (the shortest runs are the noisiest)", non_negative),
}
OUTPUT = {"dir": Param("path", "study-output", "output folder")}
RELAX = {
    "nu": Param("float", 2.0, "damping of the density runs", non_negative),
    "t_end": Param("float", 6.0, "duration of the density runs", positive),
    "dt": Param(("float", "auto"), "auto", 'time step of the density runs, or "auto"', positive),
    "courant": Param("float", 0.3, 'Courant factor of dt = "auto"', positive),
    "settled_kinetic": Param("float", 1e-3, "a density run is settled when its final kinetic "
                             "energy is below this fraction of its total energy", positive),
}
UNDAMPED = {
    "t_end": Param("float", 1.0, "the fixed time of the energy error", positive),
    "unstable_error": Param("float", 0.1, "energy error from which a run counts as unstable",
                            positive),
}
FINDINGS = {  # lists of positive numbers: key -> default
    "density_targets": [0.05, 0.02, 0.01],   # rms density errors to reach
    "energy_targets": [1e-3, 1e-5, 1e-7],    # energy errors to reach
    "breathing_targets": [0.05, 0.02, 0.01],  # breathing errors (max |R/R0 - ODE|) to reach
}
# The axes a series may vary; a value not given is Table 1's (or [relax]'s).
AXES = {
    "N": Param("int", None, "number of particles", positive),
    "h": Param("float", None, 'smoothing length, or "scaled"', positive),
    "eta": Param("float", None, 'h = eta h0 (N/N0)^(-1/3) when h = "scaled"', positive),
    "kernel": Param("str", None, "kernel", one_of(*KERNELS)),
    "integrator": Param("str", None, "integrator", one_of(*INTEGRATORS)),
    "dt": Param(("float", "auto"), None, 'time step, or "auto"', positive),
    "courant": Param("float", None, 'Courant factor of dt = "auto"', positive),
    "nu": Param("float", None, "damping coefficient", non_negative),
    "t_end": Param("float", None, "duration of the run", positive),
    "gravity": Param("str", None, '"linear" (a = -lambda x, the sheet\'s) or "self" (self-gravity '
                     'by the tree, G = "auto": the same star in equilibrium)', one_of("linear", "self")),
    "smoothing": Param("str", None, '"fixed" (every H = h, the sheet\'s) or "adaptive" (H_i = adaptive_eta '
                       '(m_i/rho_i)^(1/3), grad-h terms; h still names the run)', one_of("fixed", "adaptive")),
    "adaptive_eta": Param("float", None, 'eta of smoothing = "adaptive": about 4 pi/3 eta^3 neighbours (2.2: 45)',
                          positive),
    "viscosity": Param("float", None, "alpha of the artificial viscosity (Monaghan 1997, beta = 2 alpha); 0: none, "
                       "the sheet's", non_negative),
    # (its values are the viscosity's own [effects.viscosity] switch, checked with each run's scene)
    "switch": Param("str", None, "the viscosity's switch ([effects.viscosity] switch: "
                    + ", ".join(f'"{name}"' for name in SWITCHES) + "); with viscosity = 0 it is none"),
    "distribution": Param("str", None, 'the initial particles: "ball" (uniform in the ball, the sheet\'s), "profile" '
                          '(a random sample of the analytic profile, the breathing scene\'s) or "lattice" (a '
                          'stretch-mapped fcc lattice on it)', one_of("ball", "profile", "lattice")),
}
SERIES_KEYS = {"name", "fit", "fit_range", "quick", "reference"}
KINDS = ("density", "energy", "breathing", "affine")
TOP = {"title", "study", "output", "relax", "undamped", "findings", *KINDS}

# The most runs a study may hold. The cheapest run costs about 0.1 s and leaves a folder
# of about 40 kB (scene, summary, diagnostics): 10,000 runs are hours of work and 400 MB,
# more than any sweep the findings need (the built-in study holds a few hundred); a
# series past it is a typo (1000 N x 1000 dt), refused before anything is expanded.
MOST_RUNS = 10_000

ROW_FIELDS = ["kind", "name", "series", "status", "N", "h", "eta", "kernel", "integrator", "dt",
              "courant", "nu", "t_end", "gravity", "smoothing", "adaptive_eta", "viscosity", "switch", "steps",
              "mean_dt",
              "force_passes", "time_s", "wall_s", "cpu_s", "pairs",
              "neighbours", "threads", "density_rms", "density_max", "density_bias", "kinetic_fraction",
              "energy_error", "energy_error_max", "distribution", "breathing_error", "breathing_min",
              "affine_error", "affine_end_error", "reference", "note"]
# (an affine row also holds affine_t and affine_curve, I(t)'s eigenvalue error against time:
# in results.json and row.json, not in results.csv)


@dataclass
class Series:
    kind: str
    name: str
    axes: dict            # axis -> list of values
    fit: str | None = None
    fit_range: tuple | None = None
    quick: dict | bool = field(default_factory=dict)
    reference: bool = False


@dataclass
class Study:
    source: str
    text: str
    title: str
    study: dict
    output: dict
    relax: dict
    undamped: dict
    findings: dict
    series: list


@dataclass
class RunSpec:
    """One run: its kind, its resolved values (every axis), the series it belongs to."""

    kind: str
    values: dict
    series: list
    reference: bool = False

    @property
    def name(self):
        v = self.values
        dt = f"C{v['courant']:g}" if v["dt"] == "auto" else f"dt{v['dt']:g}"
        return (f"{self.kind}-N{v['N']}-h{v['h']:.4g}-{v['kernel']}-{v['integrator']}-{dt}"
                f"-nu{v['nu']:g}-t{v['t_end']:g}" + ("-selfgravity" if v["gravity"] == "self" else "")
                + (f"-adaptive{v['adaptive_eta']:g}" if v["smoothing"] == "adaptive" else "")
                + (f"-visc{v['viscosity']:g}" if v["viscosity"] > 0 else "")
                + (f"-{v['switch']}" if v["viscosity"] > 0 and v["switch"] != "none" else "")
                + (f"-{v['distribution']}" if v["distribution"] != "ball" else ""))

    def scene(self, seed):
        """The scene dict of this run: Table 1 with this run's values."""
        v = self.values
        effects = {"pressure": {"h": v["h"], "kernel": v["kernel"]}}
        if v["smoothing"] == "adaptive":
            effects["pressure"] = {"h": "adaptive", "eta": v["adaptive_eta"], "kernel": v["kernel"]}
        if v["gravity"] == "self":
            effects["self_gravity"] = {"G": "auto"}
        else:
            effects["linear_gravity"] = {"lambda": "auto"}
        if v["nu"] > 0:
            effects["damping"] = {"nu": v["nu"]}
        if v["viscosity"] > 0:
            effects["viscosity"] = {"alpha": v["viscosity"], "beta": 2.0 * v["viscosity"]}
            if v["switch"] != "none":
                effects["viscosity"]["switch"] = v["switch"]
        initial = {"N": v["N"], "seed": seed}
        if v["distribution"] != "ball":
            initial["distribution"] = v["distribution"]
        if self.kind == "breathing":
            initial["stretch"] = BREATHING["stretch"]
        if self.kind == "affine":
            initial["deform"] = AFFINE["deform"]
        return {"title": self.name, "star": dict(TABLE_1_STAR), "initial": initial,
                "time": {"t_end": v["t_end"], "dt": v["dt"], "courant": v["courant"],
                         "integrator": v["integrator"]},
                "output": {"dir": "output", "snapshot_interval": 0.0, "plot": False},
                "effects": effects}

    def cost_estimate(self):
        """Relative cost (pair terms ~ N neighbours steps), for scheduling only."""
        v = self.values
        R = TABLE_1_STAR["R"]
        neighbours = v["N"] * (v["h"] / R) ** 3 + 1.0
        dt = v["dt"] if v["dt"] != "auto" else v["courant"] * v["h"] / 0.7  # c ~ 0.7
        passes = 3 if v["integrator"] == "yoshida4" else 1
        return v["N"] * neighbours * passes * v["t_end"] / dt


# -- reading a study file ------------------------------------------------------------

def builtin_study():
    return Path(str(resources.files("toystar") / "studies" / "default.toml"))


def _check_floats(table, key, where, source):
    values = table.get(key)
    if values is None:
        return
    if not (isinstance(values, list) and values and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0 for x in values)):
        raise ConfigError(f"{source}: {where} {key} must be a list of positive numbers, got {values!r}")


def _read_axes(table, where, source):
    axes = {}
    for key, value in table.items():
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ConfigError(f"{source}: {where} {key} is an empty list")
        checked = []
        for v in values:
            if key == "h" and v == "scaled":
                checked.append(v)
                continue
            checked.append(read_table({key: v}, {key: AXES[key]}, where, source)[key])
        axes[key] = checked
    return axes


def _read_series(kind, k, raw, source):
    where = f"[[{kind}]] #{k + 1}"
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: {where} must be a table")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: {where} needs a name (a string)")
    where = f"[[{kind}]] '{name}'"
    unknown = [key for key in raw if key not in AXES and key not in SERIES_KEYS]
    if unknown:
        raise ConfigError(f"{source}: {where} unknown key '{unknown[0]}' "
                          f"(valid: {', '.join(list(AXES) + sorted(SERIES_KEYS))})")
    if kind in ("energy", "breathing", "affine") and "nu" in raw:
        raise ConfigError(f"{source}: {where} nu: {kind} runs are undamped (nu = 0)")
    if kind in ("breathing", "affine") and "gravity" in raw:
        raise ConfigError(f"{source}: {where} gravity: {kind} runs are under linear gravity "
                          f"(the {kind} ODE's)")
    axes = _read_axes({key: v for key, v in raw.items() if key in AXES}, where, source)
    if "eta" in axes and axes.get("h", ["scaled"]) != ["scaled"]:
        raise ConfigError(f"{source}: {where} eta needs h = \"scaled\"")
    fit = raw.get("fit")
    if fit is not None and fit not in AXES:
        raise ConfigError(f"{source}: {where} fit must name an axis ({', '.join(AXES)}), got {fit!r}")
    if fit is not None and len(axes.get(fit, [])) < 2 and not (
            fit in ("h", "N") and "N" in axes and axes.get("h") == ["scaled"]):
        raise ConfigError(f"{source}: {where} fit = '{fit}' needs at least two values of {fit}")
    fit_range = raw.get("fit_range")
    if fit_range is not None:
        _check_floats(raw, "fit_range", where, source)
        if len(fit_range) != 2 or fit_range[0] >= fit_range[1]:
            raise ConfigError(f"{source}: {where} fit_range must be [low, high], got {fit_range!r}")
    quick = raw.get("quick", {})
    if quick is not False:
        if not isinstance(quick, dict):
            raise ConfigError(f"{source}: {where} quick must be a table of axes or false")
        bad = [key for key in quick if key not in axes]
        if bad:
            raise ConfigError(f"{source}: {where} quick.{bad[0]}: not an axis of this series")
        quick = _read_axes(quick, f"{where} quick", source)
    reference = raw.get("reference", False)
    if not isinstance(reference, bool):
        raise ConfigError(f"{source}: {where} reference must be true or false")
    return Series(kind, name, axes, fit, tuple(fit_range) if fit_range else None, quick, reference)


def load_study(path=None, overrides=()):
    """The study of a file (default: the built-in study), checked, with `overrides`
    ("KEY=VALUE", as ``--set`` gives them) applied; ConfigError names the file and the
    key of the first problem."""
    path = Path(path) if path is not None else builtin_study()
    raw, text = read_toml(path, "study")
    if overrides:  # the merged tables are the study that runs, and its study.toml
        raw = apply_overrides(raw, overrides)
        text = recorded_text(path, overrides, raw)
    source = str(path)
    unknown = [k for k in raw if k not in TOP]
    if unknown:
        raise ConfigError(f"{source}: unknown section or key '{unknown[0]}' (valid: {', '.join(sorted(TOP))})")
    if not isinstance(raw.get("title", ""), str):
        raise ConfigError(f"{source}: title must be a string")
    findings_raw = raw.get("findings", {})
    if not isinstance(findings_raw, dict):
        raise ConfigError(f"{source}: [findings] must be a table")
    unknown = [k for k in findings_raw if k not in FINDINGS]
    if unknown:
        raise ConfigError(f"{source}: [findings] unknown key '{unknown[0]}' (valid: {', '.join(FINDINGS)})")
    for key in FINDINGS:
        _check_floats(findings_raw, key, "[findings]", source)
    findings = {k: findings_raw.get(k, default) for k, default in FINDINGS.items()}
    series = []
    for kind in KINDS:
        raws = raw.get(kind, [])
        if not isinstance(raws, list):
            raise ConfigError(f"{source}: [[{kind}]] must be an array of tables")
        series += [_read_series(kind, k, r, source) for k, r in enumerate(raws)]
    if not series:
        raise ConfigError(f"{source}: no [[density]], [[energy]], [[breathing]] or [[affine]] series")
    names = [(s.kind, s.name) for s in series]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup:
        raise ConfigError(f"{source}: two [[{dup[0]}]] series are named '{dup[1]}'")
    return Study(source=source, text=text, title=raw.get("title", "toystar study"),
                 study=read_table(raw.get("study", {}), STUDY, "[study]", source),
                 output=read_table(raw.get("output", {}), OUTPUT, "[output]", source),
                 relax=read_table(raw.get("relax", {}), RELAX, "[relax]", source),
                 undamped=read_table(raw.get("undamped", {}), UNDAMPED, "[undamped]", source),
                 findings=findings, series=series)


# -- the runs of a study -----------------------------------------------------------

def _defaults(study, kind):
    base = dict(TABLE_1)
    if kind == "density":
        base.update(nu=study.relax["nu"], t_end=study.relax["t_end"], dt=study.relax["dt"],
                    courant=study.relax["courant"])
    elif kind == "breathing":
        base.update(nu=0.0, t_end=BREATHING["t_end"], dt=BREATHING["dt"], distribution=BREATHING["distribution"])
    elif kind == "affine":
        base.update(nu=0.0, t_end=AFFINE["t_end"], dt=AFFINE["dt"], distribution=AFFINE["distribution"],
                    kernel=AFFINE["kernel"], adaptive_eta=AFFINE["adaptive_eta"])
    else:
        base.update(nu=0.0, t_end=study.undamped["t_end"])
    return base


def _resolve(study, kind, combo):
    values = _defaults(study, kind)
    values["N"] = study.study["N0"]
    values["h"] = study.study["h0"]
    values.update({k: v for k, v in combo.items() if k != "eta"})
    scaled_h = study.study["h0"] * (values["N"] / study.study["N0"]) ** (-1.0 / 3.0)
    if values["h"] == "scaled":
        values["h"] = combo.get("eta", 1.0) * scaled_h
    if values["viscosity"] == 0:  # no viscosity, nothing to switch: one run, however the series names it
        values["switch"] = "none"
    values["h"] = float(f"{values['h']:.6g}")  # a name and a key that read the same everywhere
    values["eta"] = float(f"{values['h'] / scaled_h:.4g}")
    return values


def _count_runs(study, quick):
    """The runs each series asks for, counted without expanding them: a ConfigError
    naming the series (and its axes' lengths) past MOST_RUNS."""
    total = 0
    for s in study.series:
        if quick and s.quick is False:
            continue
        axes = {**s.axes, **(s.quick if quick else {})}
        count = math.prod(len(values) for values in axes.values())
        total += count
        if count > MOST_RUNS:
            sizes = " x ".join(f"{len(values)} {key}" for key, values in axes.items() if len(values) > 1)
            raise ConfigError(f"{study.source}: [[{s.kind}]] '{s.name}' asks for {count} runs ({sizes}), more than "
                              f"the {MOST_RUNS} a study may hold; give its axes fewer values")
    if total > MOST_RUNS:
        raise ConfigError(f"{study.source}: the study asks for {total} runs, more than the {MOST_RUNS} a study may "
                          f"hold; give its series fewer values")
    return total


def expand(study, quick=False):
    """The distinct runs of the study (a run named by several series is made once),
    each with the list of series it belongs to; more than MOST_RUNS is a ConfigError."""
    _count_runs(study, quick)
    runs = {}
    for s in study.series:
        if quick and s.quick is False:
            continue
        axes = {**s.axes, **(s.quick if quick else {})}
        keys = list(axes)
        for combo in itertools.product(*(axes[k] for k in keys)):
            spec = RunSpec(s.kind, _resolve(study, s.kind, dict(zip(keys, combo))), [s.name], s.reference)
            if spec.name in runs:
                if s.name not in runs[spec.name].series:  # (a series names a run twice: switch without viscosity)
                    runs[spec.name].series.append(s.name)
                runs[spec.name].reference |= s.reference
            else:
                runs[spec.name] = spec
    return list(runs.values())


def check_scenes(study, specs):
    """Every run's scene as toystar checks it, before anything runs: a value the study
    allows but a scene does not (a Courant factor above 0.5, say) is a ConfigError
    naming the study file and the series."""
    for spec in specs:
        try:
            parse_scene(tomllib.loads(dump_toml(spec.scene(study.study["seed"]))),
                        f"[[{spec.kind}]] '{spec.series[0]}'")
        except ConfigError as exc:
            raise ConfigError(f"{study.source}: {exc}") from None
