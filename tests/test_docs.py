"""The documentation: every public name has a docstring and an API page, the site builds with
warnings as errors, and what the code and docs refer to is in the repository."""

import importlib
import os
import pathlib
import pkgutil
import re
import subprocess
import sys
import types

import pytest

import jaxscale as js

ROOT = pathlib.Path(js.__file__).parent.parent
NAMESPACES = ["timelaw", "path", "dynamics", "bounds", "filter", "scaler", "closedloop", "checks", "studies",
              "paper", "cli"]
TESTING = sorted(m.name for m in pkgutil.iter_modules(importlib.import_module("jaxscale.testing").__path__))


def _public_names():
    """(page, dotted name) of every public name: the namespaces' ``__all__``, the public
    functions and classes of the testing modules."""
    for ns in NAMESPACES:
        for n in importlib.import_module(f"jaxscale.{ns}").__all__:
            yield ns, f"jaxscale.{ns}.{n}"
    for mod in TESTING:
        m = importlib.import_module(f"jaxscale.testing.{mod}")
        for n, obj in vars(m).items():
            if not n.startswith("_") and callable(obj) and getattr(obj, "__module__", None) == m.__name__:
                yield "testing", f"jaxscale.testing.{mod}.{n}"


def test_every_public_name_has_a_docstring():
    """Read statically (griffe, as the API pages are), so constants need an attribute docstring
    and a NamedTuple one of its own (at run time each has an automatic ``__doc__``)."""
    griffe = pytest.importorskip("griffe")
    pkg = griffe.load("jaxscale", search_paths=[str(ROOT)], resolve_aliases=True, resolve_external=False)
    missing = []
    for _, name in _public_names():
        obj = pkg[name.removeprefix("jaxscale.")]
        if obj.docstring is None or not obj.docstring.value.strip():
            missing.append(name)
    assert not missing, f"no docstring: {missing}"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("mkdocs")
    out = tmp_path_factory.mktemp("site")
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(out)], cwd=ROOT,
                         capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert run.returncode == 0, f"mkdocs build --strict failed:\n{run.stdout}\n{run.stderr}"
    return out


def test_the_site_builds_strictly_and_every_public_name_has_a_page(site):
    missing = []
    for page, name in _public_names():
        html = (site / "api" / page / "index.html").read_text()
        if f'id="{name}"' not in html:
            missing.append(name)
    assert not missing, f"not on an API page: {missing}"
    flat = (site / "api" / "jaxscale" / "index.html").read_text()
    for n in js.__all__:
        if not isinstance(getattr(js, n), types.ModuleType):
            owner = next(ns for ns in NAMESPACES if n in importlib.import_module(f"jaxscale.{ns}").__all__)
            assert f'href="../{owner}/#jaxscale.{owner}.{n}"' in flat, f"js.{n} has no link on the jaxscale page"


def test_the_site_checker_sees_a_name_without_a_page(site):
    """The page check itself: a name that is on no page is reported."""
    html = (site / "api" / "bounds" / "index.html").read_text()
    assert 'id="jaxscale.bounds.Rows"' in html
    assert 'id="jaxscale.bounds.no_such_name"' not in html


_TEXT = [p for d in ("jaxscale", "benchmarks", "tests", "examples", "docs", ".ci") for p in (ROOT / d).rglob("*")
         if p.suffix in (".py", ".md", ".json", "") and p.is_file() and "__pycache__" not in p.parts]
_TEXT += [ROOT / "README.md", ROOT / "CHANGELOG.md"]


def test_no_reference_to_documents_outside_the_repository():
    """Docstrings and docs cite the theory pages (docs/theory/), not design notes a user of the
    repository does not have."""
    bad = [f"{p.relative_to(ROOT)}:{i + 1}" for p in _TEXT if p.name != "test_docs.py"
           for i, line in enumerate(p.read_text(errors="replace").splitlines())
           if re.search(r"FILTER\.md|FORMULATION\b|\.\./shared|seeds/", line)]
    assert not bad, f"references outside the repository: {bad}"


def test_every_docs_path_named_in_the_code_exists():
    pattern = re.compile(r"\b((?:docs|benchmarks|examples)/[\w./-]+\.(?:md|py|json|png))")
    bad = []
    for p in _TEXT:
        if p.suffix != ".py":
            continue
        for i, line in enumerate(p.read_text(errors="replace").splitlines()):
            for ref in pattern.findall(line):
                if p.parts[len(ROOT.parts)] == "tests" and not ref.startswith("docs/"):
                    continue  # the tests name made-up scripts and outputs as data
                if not (ROOT / ref).exists():
                    bad.append(f"{p.relative_to(ROOT)}:{i + 1}: {ref}")
    assert not bad, f"missing: {bad}"


def test_the_performance_page_is_what_the_results_give():
    """docs/performance.md is generated from benchmarks/results/ (``benchmarks/report.py``):
    a number typed into the page, or a result added without regenerating it, fails here."""
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "report.py"), "--check"], capture_output=True,
                         text=True)
    assert run.returncode == 0, run.stderr


def test_every_result_file_is_on_the_performance_page():
    page = (ROOT / "docs" / "performance.md").read_text()
    files = sorted(p.name for p in (ROOT / "benchmarks" / "results").glob("*.json"))
    assert files
    missing = [f for f in files if f"benchmarks/results/{f}" not in page]
    assert not missing, f"results not on the performance page: {missing}"


def _nav_pages(nav):
    for item in nav:
        if isinstance(item, dict):
            for v in item.values():
                yield from (_nav_pages(v) if isinstance(v, list) else [v])
        else:
            yield item


def test_every_page_of_the_nav_renders_with_its_figures(site):
    yaml = pytest.importorskip("yaml")

    class Loader(yaml.SafeLoader):  # mkdocs.yml may hold !!python tags; only the nav is read
        pass

    Loader.add_multi_constructor("", lambda loader, suffix, node: None)
    nav = yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=Loader)["nav"]
    images = 0
    for md in _nav_pages(nav):
        rel = md[: -len("index.md")] if md.endswith("index.md") else md[: -len(".md")] + "/"
        html = (site / rel / "index.html").read_text()
        body = re.search(r"<article[^>]*>(.*?)</article>", html, re.S).group(1)
        assert len(re.sub(r"<[^>]+>", "", body)) > 500, f"{md}: (nearly) empty page"
        for src in re.findall(r'<img[^>]*src="([^"]+)"', body):
            f = (site / rel / src).resolve()
            assert f.exists() and f.stat().st_size > 1000, f"{md}: figure {src} missing"
            images += 1
    assert images >= 5  # the block diagram, the first example's figure, the performance and demo figures
