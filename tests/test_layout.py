"""The package's layout: one subpackage per block of the paper's diagram, imports one way.

Each module may import from its own block and from the blocks ranked below it, never from
one ranked above: util → path, time law → dynamics → bounds → filter → scaler → closed loop →
checks → paper → studies → cli → the package itself → testing (docs/dev/architecture.md).
"""

import ast
import importlib
import pathlib

import pytest

import jaxscale as js

PKG = pathlib.Path(js.__file__).parent
RANK = {"_util": 0, "path": 1, "timelaw": 1, "dynamics": 2, "bounds": 3, "filter": 4, "scaler": 5,
        "closedloop": 6, "checks": 7, "paper": 8, "studies": 9, "cli": 10, "": 11, "testing": 12}
SUBPACKAGES = [b for b in RANK if b not in ("", "_util")]


def _block(module: pathlib.Path) -> str:
    rel = module.relative_to(PKG).parts
    return rel[0] if len(rel) > 1 else ""


def _imported_blocks(module: pathlib.Path):
    """(line, block) of every import of another part of jaxscale in ``module``."""
    tree = ast.parse(module.read_text())
    here = module.relative_to(PKG).parts[:-1]  # the module's package, relative to jaxscale
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: climb node.level - 1 packages from the module's own
                base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
                target = [*base, *(node.module.split(".") if node.module else [])]
                if not target:  # ``from .. import x``: x are blocks
                    for alias in node.names:
                        yield node.lineno, alias.name
                    continue
                yield node.lineno, target[0]
            elif node.module and node.module.split(".")[0] == "jaxscale":
                parts = node.module.split(".")
                yield node.lineno, parts[1] if len(parts) > 1 else ""
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "jaxscale":
                    yield node.lineno, parts[1] if len(parts) > 1 else ""


MODULES = sorted(p for p in PKG.rglob("*.py"))


@pytest.mark.parametrize("module", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_run_one_way(module):
    block = _block(module)
    assert block in RANK, f"{module}: not in a known block"
    for line, other in _imported_blocks(module):
        if other not in RANK:  # a module of the block itself (``from ._rows import ...``)
            continue
        assert RANK[other] <= RANK[block], (
            f"{module.relative_to(PKG)}:{line} imports {other or 'jaxscale'} (rank {RANK[other]}) "
            f"from {block or 'jaxscale'} (rank {RANK[block]})")


def test_the_import_check_sees_a_wrong_way_import(tmp_path):
    """The checker itself: an upward import in a copy of a bounds module is reported."""
    bad = PKG / "bounds" / "_wrong_way_probe.py"
    bad.write_text("from ..scaler import Scaler\n")
    try:
        found = [(line, b) for line, b in _imported_blocks(bad)]
        assert found == [(1, "scaler")]
        with pytest.raises(AssertionError, match="imports scaler"):
            test_imports_run_one_way(bad)
    finally:
        bad.unlink()


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_every_exported_name_exists_and_has_a_docstring(name):
    mod = importlib.import_module(f"jaxscale.{name}")
    assert mod.__doc__, f"jaxscale.{name} has no module docstring"
    exported = getattr(mod, "__all__", None)
    if name == "testing":  # a folder of modules imported by name
        return
    assert exported, f"jaxscale.{name} has no __all__"
    assert len(set(exported)) == len(exported)
    for n in exported:
        obj = getattr(mod, n)
        if callable(obj) and not isinstance(obj, type(ast)):
            assert getattr(obj, "__doc__", None), f"jaxscale.{name}.{n} has no docstring"


def test_the_flat_api_is_the_namespaces_names():
    """Each flat name is one of a namespace's exports, the same object (one name per concept)."""
    owners = {}
    for name in SUBPACKAGES:
        mod = importlib.import_module(f"jaxscale.{name}")
        for n in getattr(mod, "__all__", []):
            owners.setdefault(n, getattr(mod, n))
    for n in js.__all__:
        obj = getattr(js, n)
        if isinstance(obj, type(ast)):
            continue
        assert n in owners, f"js.{n} is exported by no namespace"
        assert owners[n] is obj


def test_every_test_folder_is_collected():
    """pyproject's testpaths lists the folders heaviest first; a folder left out would not run."""
    import tomllib

    root = PKG.parent
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["testpaths"])
    tests = root / "tests"
    have = {f"tests/{p.parent.relative_to(tests)}" if p.parent != tests else f"tests/{p.name}"
            for p in tests.rglob("test_*.py")}
    assert have <= listed, f"not in pyproject's testpaths: {sorted(have - listed)}"
