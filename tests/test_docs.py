"""The documentation site builds with --strict: a broken link, a page missing from the
nav, an unknown anchor or a failing docstring reference fails the tests (and CI). The
parameter reference is generated from the schema: every key of every table is on it."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("mkdocs", reason="the docs extra (pip install -e '.[docs]')")
pytest.importorskip("mkdocstrings_handlers.python", reason="the docs extra (pip install -e '.[docs]')")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    build = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)],
                           cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    return out


def test_the_parameter_reference_holds_every_key_of_the_schema(site):
    from toystar.effects import REGISTRY
    from toystar.simulation import scene

    page = (site / "parameters" / "index.html").read_text()
    tables = {"[star]": scene.STAR, "[initial]": scene.INITIAL, "[[initial.bodies]]": scene.BODY,
              "[time]": scene.TIME, "[output]": scene.OUTPUT}
    tables.update({f"[effects.{name}]": cls.params for name, cls in REGISTRY.items()})
    for title, params in tables.items():
        assert f"<code>{title}</code>" in page, title
        for key, param in params.items():
            assert f"<code>{key}</code>" in page, (title, key)
            assert param.help.split()[0] in page, (title, key)


def test_adding_an_effect_is_one_click_from_the_front_page(site):
    front = (site / "index.html").read_text()
    assert 'href="developer/add-an-effect/"' in front


def test_the_site_loads_nothing_from_the_network(site):
    """Every script, stylesheet and image a page loads is the site's own (KaTeX vendored
    in docs/assets/katex/), so the site, its math included, works offline."""
    import re

    for page in site.rglob("*.html"):
        html = page.read_text()
        loads = re.findall(r'<script[^>]* src="([^"]+)"', html) + re.findall(r'<img[^>]* src="([^"]+)"', html) \
            + re.findall(r'<link rel="(?:stylesheet|preload|icon)" href="([^"]+)"', html)
        remote = [url for url in loads if re.match(r"(?:[a-z]+:)?//", url)]
        assert not remote, (page.relative_to(site), remote)


def test_the_physics_page_has_its_math_for_katex(site):
    """The equations are math (arithmatex's elements, which the vendored KaTeX renders),
    and no $ of the Markdown is left in the page's text."""
    import re

    html = (site / "physics" / "index.html").read_text()
    assert html.count('<div class="arithmatex">') >= 30  # the display equations
    assert html.count('<span class="arithmatex">') >= 200
    text = re.sub(r'<(?:span|div) class="arithmatex">.*?</(?:span|div)>|<code>.*?</code>|<script.*?</script>', "",
                  html, flags=re.S)
    assert "$" not in re.sub(r"<[^>]+>", "", text)


def test_no_file_points_outside_the_repository():
    """A user of the package has neither the project's shared notes nor its design file."""
    paths = [*ROOT.glob("docs/**/*.md"), *ROOT.glob("*.md"), *ROOT.glob("*.toml"), *ROOT.glob("*.py"),
             *ROOT.glob("toystar/**/*.py"), *ROOT.glob("toystar/**/*.toml"), *ROOT.glob("benchmarks/*.py"),
             *ROOT.glob("tests/*.py")]
    # spelled in pieces, so that this file is held to the rule too
    outsides = ("DESIGN" + ".md", ".." + "/shared", "shared" + "/")
    for path in paths:
        text = path.read_text()
        for outside in outsides:
            assert outside not in text, (path, outside)


def test_the_readme_gives_the_commands_ci_runs():
    """The README's two commands are the ones a newcomer types: the test command is
    exactly what .ci/run runs, and the exercise's command installs and runs params.toml."""
    import re

    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert blocks[0].strip() == ("python3 -m venv .venv && .venv/bin/pip install -e . && "
                                 ".venv/bin/toystar run params.toml")
    assert blocks[1].strip() in (ROOT / ".ci" / "run").read_text()
