"""The docs follow the code without a docs build: the code-layout page lists exactly the
modules that exist, every module says what it is, the module paths and ``toystar.x.y``
names the pages give exist, and the code the developer guides quote is in the files
they name."""

import ast
import importlib
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "toystar"
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md")) + [ROOT / "README.md", ROOT / "PACKAGE.md"]


def _hook():
    spec = importlib.util.spec_from_file_location("code_layout", DOCS / "_hooks" / "code_layout.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _modules():
    return {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}


def test_code_layout_page_is_current():
    hook = _hook()
    committed = hook.PAGE.read_text()
    assert hook.filled(committed) == committed, f"docs/developer/code-layout.md is stale: run `{hook.REGENERATE}`"


def test_code_layout_names_every_module_and_nothing_else():
    """The page's generated list holds every module under toystar/ once, and no path
    in its hand-written prose names a file or folder that does not exist."""
    hook = _hook()
    page = hook.PAGE.read_text()
    listed = re.findall(r"^\| `([^`]+\.py)` \|", hook.render(), flags=re.M)
    assert sorted(listed) == sorted(_modules())
    committed = re.findall(r"^\| `([^`]+\.py)` \|", page, flags=re.M)
    assert sorted(committed) == sorted(_modules()), f"stale: run `{hook.REGENERATE}`"
    head, _, rest = page.partition(hook.START)
    prose = head + rest.partition(hook.END)[2]
    for token in re.findall(r"`([\w./-]+(?:\.py|\.toml|\.md|/))`", prose):
        assert (PACKAGE / token).exists() or (ROOT / token).exists(), f"code-layout.md names `{token}`"


def test_every_module_has_a_docstring():
    missing = [m for m in sorted(_modules()) if not ast.get_docstring(ast.parse((PACKAGE / m).read_text()))]
    assert not missing, f"modules without a docstring saying what they are: {missing}"


def _dotted_names():
    for page in PAGES:
        for name in re.findall(r"`(toystar(?:\.[A-Za-z_]\w*)+)(?:\(\))?`", page.read_text()):
            yield page.relative_to(ROOT).as_posix(), name


@pytest.mark.parametrize("page, name", sorted(set(_dotted_names())))
def test_dotted_names_in_the_docs_exist(page, name):
    """A `toystar.x.y` a page names is a module, or a name in one (imports the module,
    so only the light ones: none of the names the pages give is in a compiled module
    that reading them would compile)."""
    parts = name.split(".")
    for depth in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:depth]))
        except ModuleNotFoundError:
            continue
        for attr in parts[depth:]:
            assert hasattr(obj, attr), f"{page} names `{name}`: {obj.__name__} has no {attr}"
            obj = getattr(obj, attr)
        return
    raise AssertionError(f"{page} names `{name}`, which is no module")


def _excerpts():
    """Code blocks in the pages whose first line is a comment naming a file of the
    repository (``# toystar/physics/balsara.py``): quotes of that file, `...` where
    lines are left out."""
    for page in PAGES:
        for block in re.findall(r"^```\w*\n(.*?)^```", page.read_text(), flags=re.M | re.S):
            first, _, body = block.partition("\n")
            found = re.fullmatch(r"# ([\w/.-]+\.py)(?: .*)?", first.strip())
            if found:
                yield page.relative_to(ROOT).as_posix(), found[1], body


@pytest.mark.parametrize("page, path, body", list(_excerpts()), ids=lambda v: v if "\n" not in v else "")
def test_quoted_code_is_in_the_file_it_names(page, path, body):
    """Each run of lines of the quote (between `...` lines) is in the file as it is, in
    order: a guide's walk-through cannot show code the file no longer has."""
    assert (ROOT / path).is_file(), f"{page} quotes {path}, which does not exist"
    source = (ROOT / path).read_text()
    at = 0
    for run in re.split(r"^\s*\.\.\.\s*$\n?", body, flags=re.M):
        run = run.strip("\n")
        if not run.strip():
            continue
        found = source.find(run, at)
        assert found >= 0, f"{page} quotes {path}, which no longer has (after what came before):\n{run}"
        at = found + len(run)


# files a walk-through creates, which the repository does not hold
EXAMPLE_FILES = {"toystar/physics/smoothing_kernels/wendland_c6.py"}  # add-a-kernel.md's new kernel


def test_paths_the_pages_name_exist():
    """Every `toystar/...`, `tests/...`, `benchmarks/...` or `docs/...` path a page names
    in code is a file or folder of the repository (a path with a glob or a placeholder in
    capitals is a pattern, not a path)."""
    stale = []
    for page in PAGES:
        for path in re.findall(r"`((?:toystar|tests|benchmarks|docs)/[\w./-]*)`", page.read_text()):
            if path not in EXAMPLE_FILES and not re.search(r"[A-Z]{3}", path) and not (ROOT / path).exists():
                stale.append(f"{page.relative_to(ROOT)}: `{path}`")
    assert not stale, stale


def test_the_readme_keeps_the_newcomers_path_short():
    """The README stays a front page (250 lines at most) whose first two code blocks are
    its two commands: run the exercise, run the tests."""
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    blocks = re.findall(r"```bash\n(.*?)```", readme, re.S)
    assert blocks[0].strip().endswith("toystar run params.toml") and "pytest" in blocks[1]
