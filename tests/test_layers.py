"""The package's layers: every import of a toystar module (at the top of a file or
inside a function) goes to the same or a lower layer, and reading a scene imports no
numba."""

import ast
import json
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "toystar"

# lowest first; a module may import its own layer and the layers below it
LAYERS = [
    {"toystar.version", "toystar.errors", "toystar.parallel", "toystar.state", "toystar.schema", "toystar.caches",
     "toystar.environment"},
    {"toystar.compile"},  # the loop machinery: specialised copies, chunked loops, generated passes
    {"toystar.physics"},
    {"toystar.neighbours"},
    {"toystar.integrators"},
    {"toystar.schemes"},  # the SPH formulations: the list, the container, H, the ordered passes
    {"toystar.effects"},
    {"toystar.io", "toystar.analysis"},
    {"toystar.figures"},
    {"toystar.simulation"},
    {"toystar.tools"},
    {"toystar.cli", "toystar.__main__", "toystar.api", "toystar"},  # the package itself: its API
]


def layer_of(module):
    parts = module.split(".")
    for depth in range(len(parts), 0, -1):
        name = ".".join(parts[:depth])
        for k, layer in enumerate(LAYERS):
            if name in layer:
                return k
    raise AssertionError(f"{module} is in no layer")


def module_name(path):
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def toystar_imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.split(".")[0] == "toystar")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "toystar":
            yield node.module


def test_imports_go_only_downward():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = module_name(path)
        for target in toystar_imports(path):
            if layer_of(target) > layer_of(here):
                upward.append(f"{here} imports {target}")
    assert not upward, upward


def test_every_package_module_has_a_layer():
    for path in PACKAGE.rglob("*.py"):
        layer_of(module_name(path))


def test_reading_a_scene_imports_no_numba():
    """Parsing and checking a scene (every built-in one) is light: no numba, no SPH."""
    code = ("import sys, json\n"
            "from toystar.simulation.scene import builtin_scenes, load_scene\n"
            "for path in builtin_scenes().values():\n"
            "    load_scene(path)\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'toystar'))))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert "numba" not in loaded
    assert not any(m.startswith(("toystar.neighbours", "toystar.physics.kernels")) for m in loaded), loaded


# the study package's modules, lowest first: each imports only those before it
STUDY_ORDER = ["toystar.tools.study.schema", "toystar.tools.study.runs", "toystar.tools.study.records",
               "toystar.tools.study.scheduling", "toystar.tools.study"]


def test_the_study_package_imports_one_way():
    """toystar/tools/study/: schema (the file and its runs) <- runs (one run, scored) <-
    scheduling (the pool, the cluster, stopping); records (rows, record, tables) takes
    the schema only; the package's __init__ (the whole study) takes them all."""
    folder = PACKAGE / "tools" / "study"
    modules = {module_name(path): path for path in folder.glob("*.py")}
    assert sorted(modules) == sorted(STUDY_ORDER)
    backward = []
    for here, path in modules.items():
        for target in toystar_imports(path):
            if target in STUDY_ORDER and STUDY_ORDER.index(target) >= STUDY_ORDER.index(here):
                backward.append(f"{here} imports {target}")
    assert not backward, backward
    assert all(path.read_text().count("\n") <= 450 for path in modules.values())



# the run's modules in toystar/simulation/, lowest first: each imports only those before it
RUN_ORDER = ["toystar.simulation.watchdog", "toystar.simulation.time_loop", "toystar.simulation.run",
             "toystar.simulation.final_outputs", "toystar.simulation.resume", "toystar.simulation.driver"]


def test_the_run_modules_import_one_way():
    """watchdog (the checks, the signals, Interrupted) <- time_loop (evolve, one step) <-
    run (the Run: the two as its parts, and its outputs) <- final_outputs (the summary,
    the files after the time loop) <- resume (--resume) <- driver (run_scene, the entry)."""
    backward = []
    for here in RUN_ORDER:
        path = PACKAGE.parent / (here.replace(".", "/") + ".py")
        for target in toystar_imports(path):
            if target in RUN_ORDER and RUN_ORDER.index(target) >= RUN_ORDER.index(here):
                backward.append(f"{here} imports {target}")
        assert path.read_text().count("\n") <= 450, here
    assert not backward, backward


# the bench (benchmarks/, the source repository's, not installed): the script takes the
# report and the measurements, the report takes neither, the measurements the baseline
BENCH_IMPORTS = {"bench": {"bench_measurements", "bench_report"}, "bench_report": set(),
                 "bench_measurements": {"baseline"}, "baseline": set()}


def imported_modules(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_the_bench_lives_beside_the_package_and_imports_one_way():
    """benchmarks/: modules of at most 450 lines importing one way; the package imports
    none of them (toystar bench loads benchmarks/bench.py by its path, where it exists)."""
    folder = PACKAGE.parent / "benchmarks"
    for name, allowed in BENCH_IMPORTS.items():
        path = folder / f"{name}.py"
        assert set(imported_modules(path)) & set(BENCH_IMPORTS) <= allowed, name
        assert path.read_text().count("\n") <= 450, name
    for path in PACKAGE.rglob("*.py"):
        assert not set(imported_modules(path)) & set(BENCH_IMPORTS), path


def test_the_fast_lanes_slow_list_names_tests_that_exist():
    """tests/conftest.py's SLOW keeps long tests out of `pytest -m "not slow"`: a name
    that no longer exists there would quietly put a renamed long test back in the lane."""
    from conftest import KIND_OF, SLOW

    tests = Path(__file__).parent
    for name in SLOW:
        assert name in KIND_OF, name
        text = (tests / name).read_text()
        for function in SLOW[name]:
            assert f"def {function}(" in text, f"{name}::{function}"
    assert sorted(KIND_OF) == sorted(p.name for p in tests.glob("test_*.py"))


# the snapshots (toystar/io/): the layout both sides share, the writer and the reader
# apart, and the front (snapshots) the rest of toystar imports them through
SNAPSHOT_IMPORTS = {"toystar.io.snapshot_layout": set(),
                    "toystar.io.snapshot_writer": {"toystar.io.snapshot_layout"},
                    "toystar.io.snapshot_reader": {"toystar.io.snapshot_layout"},
                    "toystar.io.snapshots": {"toystar.io.snapshot_writer", "toystar.io.snapshot_reader"}}


def test_the_snapshot_writer_and_reader_are_apart():
    """snapshot_layout (the names and units) imports neither side; the writer and the
    reader take the layout only, not each other; each module at most 300 lines."""
    for name, allowed in SNAPSHOT_IMPORTS.items():
        path = PACKAGE.parent / (name.replace(".", "/") + ".py")
        assert set(toystar_imports(path)) & set(SNAPSHOT_IMPORTS) == allowed, name
        assert path.read_text().count("\n") <= 300, name


def test_specialised_copies_are_made_in_the_compile_package_only():
    """physics/ holds no loop machinery: a compiled copy of a template (types.FunctionType
    over its code, with globals bound) is made by toystar/compile/specialise.py alone,
    which the kernels, the adaptive-h rows and the chunked loops call."""
    makers = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Attribute) and node.attr == "FunctionType" and isinstance(node.value, ast.Name)
                    and node.value.id == "types") or (isinstance(node, ast.ImportFrom) and node.module == "types"):
                makers.append(module_name(path))
    assert makers == ["toystar.compile.specialise"], makers
