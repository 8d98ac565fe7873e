"""MkDocs hook: the parameter reference, rendered from toystar's own schema at build time.

docs/parameters.md holds the marker ``<!-- parameters -->``; this hook replaces it with
one table per scene table ([star], [initial], [[initial.bodies]], [time], [output]) and
per effect, read from the ``Param`` definitions that validate every scene
(toystar/simulation/scene.py, toystar/effects/*.py). Every key, its type, default,
range and help text come from the code, so the page cannot drift from it.
"""

import sys
from pathlib import Path

MARKER = "<!-- parameters -->"
ROOT = Path(__file__).resolve().parents[2]  # the repository (docs/_hooks/ is two below)

TYPE_WORDS = {"float": "number", "int": "integer", "str": "string", "path": "file name",
              "bool": "true/false", "vec3": "[x, y, z]"}


def _schema():
    """The tables and the effects' registry, imported from this checkout's toystar."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from toystar.effects import REGISTRY
    from toystar.simulation import scene

    tables = [("[star]", "the polytrope: its radius, mass, index and constant", scene.STAR),
              ("[initial]", "the initial particles: a file, or N drawn from [star]", scene.INITIAL),
              ("[[initial.bodies]]", "generated bodies instead (one table each; `toystar run "
               "collision` uses two)", scene.BODY),
              ("[time]", "the time stepping", scene.TIME),
              ("[output]", "what is written, and where", scene.OUTPUT)]
    return tables, REGISTRY, scene.TOP


def _kind(kind):
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(TYPE_WORDS.get(k, f'`"{k}"`') for k in kinds)


def _default(param):
    from toystar.schema import REQUIRED

    if param.default is REQUIRED:
        return "required"
    if param.default is None:
        return "none"
    value = param.default
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple):
        return "`[" + ", ".join(f"{v:g}" for v in value) + "]`"
    return f"`{value!r}`"


def _range(param):
    """What the parameter's check admits, in its own words: the check is run on values it
    must refuse (a negative number, a huge one, a word no choice can be) and its message,
    up to ", got ...", is the range."""
    if param.check is None:
        return ""
    kinds = param.kind if isinstance(param.kind, tuple) else (param.kind,)
    probes = {"float": (-1.0, 1e300), "int": (-1, 2 ** 62), "str": ("\x01?",), "path": ("\x01?",)}
    for kind in kinds:
        for probe in probes.get(kind, ()):
            try:
                message = param.check(probe)
            except Exception:  # a check that cannot take the probe says nothing of the range
                continue
            if message:
                return message.split(", got")[0].replace("must be ", "")
    return ""


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(params):
    lines = ["| key | type | default | range | what it does |", "| --- | --- | --- | --- | --- |"]
    for name, param in params.items():
        lines.append(f"| `{name}` | {_kind(param.kind)} | {_default(param)} | {_cell(_range(param))} "
                     f"| {_cell(param.help)} |")
    return "\n".join(lines)


def render():
    """The reference's Markdown."""
    tables, registry, top = _schema()
    out = ["## Scene tables", "",
           "A scene file holds these tables, and `title` and `description` (strings) at the top "
           f"(every top-level name: {', '.join(f'`{t}`' for t in sorted(top))}). A key not listed is "
           "an error naming it.", ""]
    for title, what, params in tables:
        out += [f"### `{title}`", "", what[0].upper() + what[1:] + ".", "", _table(params), ""]
    out += ["## Effects", "",
            "Each `[effects.NAME]` table turns an effect on; an effect a scene does not name is not "
            f"built. The effects, in the order they are applied: {', '.join(f'`{n}`' for n in registry)}.", ""]
    for name, cls in registry.items():
        out += [f"### `[effects.{name}]`", "", f"{cls.summary}.", ""]
        if cls.equation:
            out += [f"Equation: `{cls.equation}`", ""]
        out += [_table(cls.params) if cls.params else "No parameters.", ""]
    return "\n".join(out)


def on_page_markdown(markdown, page, **kwargs):
    if MARKER in markdown:
        return markdown.replace(MARKER, render())
    return markdown
