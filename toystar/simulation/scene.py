"""Scenes: a TOML file that says what to simulate, read with tomllib into a typed,
validated :class:`Scene`. ``params.toml`` at the project root is the sheet's
production run; built-in scenes live in ``toystar/scenes/`` and run by name.
"""

import copy
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from toystar.effects import REGISTRY
from toystar.errors import UNPRINTABLE, ConfigError, escaped
from toystar.integrators import INTEGRATORS
from toystar.physics.affine import bounded_gradient, invertible
from toystar.schema import (
    REQUIRED,
    Param,
    courant_range,
    did_you_mean,
    has_control_characters,
    non_negative,
    one_of,
    positive,
    read_table,
)

STAR = {
    "R": Param("float", 0.75, "radius R of the polytrope", positive),
    "M": Param("float", 2.0, "mass M of the polytrope", positive),
    "n": Param("float", 1.0, "polytropic index n (gamma = 1 + 1/n is derived)", positive),
    "K": Param("float", 0.1, "polytropic constant K", positive),
}
BODY = {
    "N": Param("int", REQUIRED, "number of particles", positive),
    "R": Param("float", REQUIRED, "radius of the uniform ball", positive),
    "M": Param("float", REQUIRED, "mass of the body", positive),
    "seed": Param("int", 42, "random seed of the sample", non_negative),
    "offset": Param("vec3", (0.0, 0.0, 0.0), "centre of the body"),
    "velocity": Param("vec3", (0.0, 0.0, 0.0), "bulk velocity of the body"),
    "centre": Param("bool", False, "shift the sample so its centre of mass is exactly at "
                    "offset (the random sample's is not)"),
}
INITIAL = {
    "file": Param("path", None, "particle file (x y z vx vy vz m per line); created with "
                  "the mk_ini logic from N, seed and [star] when it does not exist"),
    "N": Param("int", 1000, "particles of a created file", positive),
    "seed": Param("int", 42, "random seed of a created file (and of distribution = \"profile\")",
                  non_negative),
    "distribution": Param("str", "ball", 'where the N particles go: "ball" (uniform in the ball of radius '
                          '[star] R, the mk_ini logic), "profile" (a random sample of the scene\'s analytic '
                          'equilibrium) or "lattice" (a stretch-mapped fcc lattice on it, deterministic)',
                          one_of("ball", "profile", "lattice")),
    "stretch": Param("float", 1.0, "factor on every position after the draw (at rest: 1.15 starts the "
                     "breathing mode 15 % wide)", positive),
    "deform": Param("mat3", None, "A(0) of an affine star (docs/physics.md, \"Affine toy stars\"): every "
                    "particle x -> A(0) x about the centre of mass, after the draw (or the file), e.g. "
                    "[[1.1, 0, 0], [0, 0.95, 0], [0, 0, 0.95]]; det > 0", invertible),
    "velocity_gradient": Param("mat3", None, "A'(0) of an affine star: v -> v + A'(0) x, x the undeformed "
                               "position about the centre of mass", bounded_gradient),
}
# [initial.rotate]: the steadily rotating spheroid A = Rot_z(omega t) diag(a, a, c)
ROTATE = {
    "a": Param("float", REQUIRED, "equatorial axis factor a of A(0) = diag(a, a, c)", positive),
    "c": Param(("float", "auto"), "auto", 'polar axis factor c, or "auto": c = a^(-2(gamma-1)/(gamma+1)), '
               "the steady spheroid's", positive),
    "omega": Param(("float", "auto"), "auto", 'rotation rate about z (A\'(0) = omega Jz A(0)), or "auto": '
                   "omega^2 = lambda (1 - c^2/a^2), the steady spheroid's (needs a > c and "
                   "[effects.linear_gravity])"),
}
TIME = {
    "t_end": Param("float", 20.0, "simulation end time", positive),
    "dt": Param(("float", "auto"), 0.01, 'time step, or "auto" for a Courant-limited step', positive),
    "courant": Param("float", 0.3, 'Courant factor C of dt = "auto": dt = C times the shortest '
                     "time scale, 0 < C <= 0.5 (the estimated stability limit)", courant_range),
    "integrator": Param("str", "leapfrog", "integrator: " + ", ".join(INTEGRATORS),
                        one_of(*INTEGRATORS)),
}
OUTPUT = {
    "dir": Param("path", "output", "output folder"),
    "snapshot_interval": Param("float", 1.0, "simulated time between snapshots "
                               "(0: only the initial and final states)", non_negative),
    "plot": Param("bool", True, "draw the radial density plot at the end"),
    "diagnostics_every": Param(("int", "auto"), "auto", 'steps between rows of diagnostics.csv, or '
                               '"auto": about 400 rows over the run', positive),
}
TOP = {"title", "description", "star", "initial", "time", "output", "effects"}


@dataclass
class Body:
    N: int
    R: float
    M: float
    seed: int
    offset: tuple
    velocity: tuple
    centre: bool = False


@dataclass
class Scene:
    """A validated scene. ``effects`` maps each named effect to its checked parameters."""

    source: str
    title: str
    description: str
    star: dict
    initial: dict
    bodies: list
    time: dict
    output: dict
    effects: dict
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def gamma(self):
        return 1.0 + 1.0 / self.star["n"]


def builtin_scenes():
    """{name: path} of the scenes shipped in toystar/scenes."""
    folder = resources.files("toystar") / "scenes"
    return {p.name[:-5]: Path(str(p)) for p in sorted(folder.iterdir(), key=lambda p: p.name)
            if p.name.endswith(".toml")}


def table_1():
    """The sheet's production run (Table 1) as the scene's TOML tables: the built-in
    ``toystar`` scene, the one place Table 1 is written (``params.toml`` is a copy of
    that file, checked by a test). The bench, the study and the tests start from it."""
    return tomllib.loads(builtin_scenes()["toystar"].read_text())


def resolve_scene(name_or_path):
    """A path to a scene file: an existing file, else a built-in scene's name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix == ".toml":
        return path
    scenes = builtin_scenes()
    if name_or_path in scenes:
        return scenes[name_or_path]
    raise ConfigError(f"{name_or_path}: no such scene file or built-in scene "
                      f"(built-in: {', '.join(scenes)}; 'toystar init NAME' writes one to edit)")


def read_toml(path, what):
    """(tables, text) of a TOML file; a missing, unreadable or malformed file is a
    one-line ConfigError naming it (`what`: "scene", "study")."""
    from toystar.io.particles import not_a_regular_file

    why = not_a_regular_file(path)
    if why is not None:
        raise ConfigError(f"{path}: {why}; give a {what} file")
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        hint = (f"; 'toystar init' writes the exercise's scene to {path}, 'toystar init NAME -o {path}' a built-in "
                f"one ('toystar scenes' lists them)" if what == "scene" else "")
        raise ConfigError(f"{path}: {what} file not found{hint}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the {what} file ({exc})") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def load_scene(name_or_path):
    path = resolve_scene(name_or_path)
    return parse_scene(read_toml(path, "scene")[0], str(path))


def scene_and_text(name_or_path, overrides=()):
    """(Scene, its TOML text) of a scene file or built-in name, with `overrides`
    ("KEY=VALUE" texts, as ``--set`` gives them) applied: the text is then the merged
    tables (dump_toml) under a comment naming the file and the overrides, so that the
    run's scene copy holds the run that was made."""
    path = resolve_scene(name_or_path)
    raw, text = read_toml(path, "scene")
    if not overrides:
        return parse_scene(raw, str(path)), text
    raw = apply_overrides(raw, overrides)
    parse_scene(raw, str(path))  # the file's own one-line errors, before anything is written
    text = recorded_text(path, overrides, raw)
    return parse_scene(tomllib.loads(text), str(path)), text


def parse_override(text):
    """(["initial", "N"], 4000) of a ``--set`` text "initial.N=4000": the value is read as a
    TOML value (4000, 0.1, true, "x", [1, 2, 3]), or taken as a bare string where it is
    none (adaptive, auto). A text holding a control character (a newline, which would
    start a TOML line of its own; a tab too) is refused: a string value carries one as TOML's
    escape, --set 'description="two\\nlines"'."""
    if UNPRINTABLE.search(text):
        raise ConfigError(f"--set {text}: holds a control character; give one KEY=VALUE on one line (a string "
                          f"value may hold TOML's escapes, \\n for a newline)")
    key, eq, value = text.partition("=")
    path = key.strip().split(".")
    if not eq or not all(part.strip() for part in path):
        raise ConfigError(f"--set {text}: expected KEY=VALUE with a dotted key, e.g. initial.N=4000 or "
                          f"effects.pressure.h=0.2")
    value = value.strip()
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    return [part.strip() for part in path], parsed


def recorded_text(path, overrides, raw):
    """The TOML text of the tables `raw` that ran: file `path` with the --set texts
    `overrides` applied, under a comment naming them (escaped: one comment line,
    whatever the file's name holds)."""
    return f"# {escaped(path)} with {escaped(' '.join('--set ' + o for o in overrides))}\n" + dump_toml(raw)


def apply_overrides(raw, overrides):
    """A copy of the TOML tables `raw` with each "KEY=VALUE" of `overrides` set (later ones
    win); a missing table on the key's path is created, an index picks an element of
    an array of tables (initial.bodies.0.N=500)."""
    merged = copy.deepcopy(raw)
    for text in overrides:
        path, value = parse_override(text)
        table = merged
        for depth, part in enumerate(path[:-1]):
            where = ".".join(path[:depth + 1])
            if isinstance(table, list):
                if not part.isdigit() or int(part) >= len(table):
                    raise ConfigError(f"--set {text}: {'.'.join(path[:depth])} has {len(table)} elements "
                                      f"(indices 0 to {len(table) - 1}), got {part!r}")
                table = table[int(part)]
            else:
                table = table.setdefault(part, {})
            if not isinstance(table, (dict, list)):
                raise ConfigError(f"--set {text}: {where} is a value, not a table")
        if isinstance(table, list):
            raise ConfigError(f"--set {text}: {'.'.join(path[:-1])} is an array of tables; give an index "
                              f"({'.'.join(path[:-1])}.0.{path[-1]})")
        table[path[-1]] = value
    return merged


def parse_scene(raw, source="<scene>"):
    """Check a scene's tables; raise ConfigError naming the first problem."""
    unknown = [k for k in raw if k not in TOP]
    if unknown:
        raise ConfigError(f"{source}: unknown section or key '{unknown[0]}'"
                          f"{did_you_mean(unknown[0], TOP)} (valid: {', '.join(sorted(TOP))})")
    for key in ("title", "description"):
        if key in raw and not isinstance(raw[key], str):
            raise ConfigError(f"{source}: {key} must be a string")
        if key in raw and has_control_characters(raw[key]):
            raise ConfigError(f"{source}: {key} must not contain control characters (NUL, ESC, ...), "
                              f"got {raw[key]!r}")
    star = read_table(raw.get("star", {}), STAR, "[star]", source)
    if not isinstance(raw.get("initial", {}), dict):
        raise ConfigError(f"{source}: [initial] must be a table")
    initial_raw = dict(raw.get("initial", {}))
    bodies_raw = initial_raw.pop("bodies", [])
    rotate_raw = initial_raw.pop("rotate", None)
    if not isinstance(bodies_raw, list):
        raise ConfigError(f"{source}: [[initial.bodies]] must be an array of tables")
    initial = read_table(initial_raw, INITIAL, "[initial]", source)
    bodies = [Body(**read_table(b, BODY, f"[[initial.bodies]] #{k + 1}", source))
              for k, b in enumerate(bodies_raw)]
    if bodies and initial["file"] is not None:
        raise ConfigError(f"{source}: [initial] give either file or [[initial.bodies]], not both")
    for key in ("distribution", "stretch"):  # the bodies are balls of their own R and M
        if bodies and key in initial_raw:
            raise ConfigError(f"{source}: [initial] {key} applies to the [star]'s particles, "
                              f"not to [[initial.bodies]]")
    initial["rotate"] = _read_rotate(rotate_raw, initial_raw, bool(bodies), source)
    if not bodies and initial["file"] is None:
        bodies = [Body(initial["N"], star["R"], star["M"], initial["seed"], (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0))]
    time = read_table(raw.get("time", {}), TIME, "[time]", source)
    output = read_table(raw.get("output", {}), OUTPUT, "[output]", source)
    effects_raw = raw.get("effects", {})
    if not isinstance(effects_raw, dict):
        raise ConfigError(f"{source}: [effects] must be a table of effect tables")
    effects = {}
    for name in effects_raw:
        if name not in REGISTRY:
            raise ConfigError(f"{source}: unknown effect '{name}'{did_you_mean(name, REGISTRY)} "
                              f"(valid: {', '.join(REGISTRY)})")
    for name, cls in REGISTRY.items():  # the registry's order, whatever the file's
        if name in effects_raw:
            effects[name] = read_table(effects_raw[name], cls.params, f"[effects.{name}]", source)
    _check_fields(effects, source)
    rotate = initial["rotate"]
    if rotate is not None and rotate["omega"] == "auto" and "linear_gravity" not in effects:
        raise ConfigError(f"{source}: [initial.rotate] omega = \"auto\" (the steady spheroid's rate) needs "
                          f"[effects.linear_gravity]")
    return Scene(source=source, title=raw.get("title", Path(source).stem),
                 description=raw.get("description", ""), star=star, initial=initial,
                 bodies=bodies, time=time, output=output, effects=effects, raw=raw)


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(text, where):
    if any("\ud800" <= ch <= "\udfff" for ch in text):  # (a file name's undecodable bytes)
        raise ConfigError(f"<scene>: {where}: {text!r} holds characters that are not Unicode text")
    escaped = []
    for ch in text:
        if ch in '"\\':
            escaped.append("\\" + ch)
        elif ch in "\n\t":
            escaped.append("\\n" if ch == "\n" else "\\t")
        elif ord(ch) < 32 or ord(ch) == 127:  # the checks refuse them, by name: TOML must carry them there
            escaped.append(f"\\u{ord(ch):04x}")
        else:
            escaped.append(ch)
    return '"' + "".join(escaped) + '"'


def _toml_key(key, where):
    if not isinstance(key, str):
        raise ConfigError(f"<scene>: {where or 'the scene'}: the key {key!r} is not a string")
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key, where)


def _plain(value):
    """A numpy scalar or array as the Python number or list it holds (what notebooks pass)."""
    return value.tolist() if type(value).__module__ == "numpy" and hasattr(value, "tolist") else value


def _read_rotate(rotate_raw, initial_raw, bodies, source):
    """[initial.rotate] checked (its "auto" values are resolved with the particles:
    simulation.affine_start), or None."""
    for key in ("deform", "velocity_gradient"):  # the affine options apply to the [star]'s particles
        if bodies and key in initial_raw:
            raise ConfigError(f"{source}: [initial] {key} applies to the [star]'s particles, "
                              f"not to [[initial.bodies]]")
    if rotate_raw is None:
        return None
    if bodies:
        raise ConfigError(f"{source}: [initial.rotate] applies to the [star]'s particles, not to [[initial.bodies]]")
    for key in ("deform", "velocity_gradient"):
        if key in initial_raw:
            raise ConfigError(f"{source}: [initial] give either {key} or [initial.rotate] (which sets A(0) and "
                              f"A'(0)), not both")
    return read_table(rotate_raw, ROTATE, "[initial.rotate]", source)


def _check_fields(effects, source):
    """Every per-particle field an effect of the scene needs is one another provides
    (Effect.needs, Effect.provides); else a one-line error naming the effect that would."""
    provided = {f for name, values in effects.items() for f in REGISTRY[name].provides(values)}
    for name, values in effects.items():
        for needed, why in REGISTRY[name].needs(values).items():
            if needed not in provided:
                givers = [n for n, cls in REGISTRY.items()
                          if needed in cls.provides({k: p.default for k, p in cls.params.items()})]
                where = f"[effects.{givers[0]}]" if givers else "an effect that provides it"
                raise ConfigError(f"{source}: [effects.{name}] {why} needs {where} (the per-particle {needed}, "
                                  "which no effect of the scene provides)")


def _toml_value(value, where="<scene>"):
    value = _plain(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return repr(int(value))
    if isinstance(value, float):
        return repr(float(value))
    if isinstance(value, str):
        return _toml_string(value, where)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v, where) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k, where)} = {_toml_value(v, f'{where}.{k}')}"
                               for k, v in value.items() if v is not None) + "}"
    raise ConfigError(f"<scene>: {where}: cannot write {value!r} ({type(value).__name__}) as TOML: give a number, "
                      f"a string, true/false, or a list or table of those")


def _is_tables(value):
    return isinstance(value, list) and bool(value) and all(isinstance(e, dict) for e in value)


def dump_toml(raw):
    """TOML text of a scene dict (scalars, arrays, tables, arrays of tables), so that
    scenes built in code can be stored and resumed like files. numpy scalars and arrays
    are written as the numbers they hold; a key whose value is None is left out (its
    default applies); anything else TOML cannot hold is a ConfigError naming its key."""
    lines = []

    def table(prefix, t, where):
        if not isinstance(t, dict):
            raise ConfigError(f"<scene>: {where or 'the scene'} must be a table (a dict), got {t!r}")
        t = {k: _plain(v) for k, v in t.items() if v is not None}
        scalars = {k: v for k, v in t.items() if not isinstance(v, dict) and not _is_tables(v)}
        if prefix and (scalars or not t):
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{_toml_key(k, where)} = {_toml_value(v, f'{where}.{k}' if where else str(k))}")
        for k, v in t.items():
            name = f"{prefix}.{_toml_key(k, where)}" if prefix else _toml_key(k, where)
            inner = f"{where}.{k}" if where else str(k)
            if isinstance(v, dict):
                table(name, v, inner)
            elif _is_tables(v):
                for e in v:
                    lines.append(f"[[{name}]]")
                    lines.extend(f"{_toml_key(kk, inner)} = {_toml_value(vv, f'{inner}.{kk}')}"
                                 for kk, vv in e.items() if _plain(vv) is not None)
    table("", raw, "")
    return "\n".join(lines) + "\n"
