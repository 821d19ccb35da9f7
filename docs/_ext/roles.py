"""A griffe extension for the docs build: the docstrings' Sphinx-style cross-reference roles
(``:func:`scale```, ``:class:`~jaxscale.Scaler```) become links to the API pages.

A role whose target is a public name (one of a namespace's ``__all__``, or a flat name of
``jaxscale``) links to the page that documents it; any other target (a private helper, a
module) is shown as code. Used by mkdocs.yml's mkdocstrings options.
"""

from __future__ import annotations

import importlib
import re

import griffe

NAMESPACES = ["timelaw", "path", "dynamics", "bounds", "filter", "scaler", "closedloop", "checks", "studies",
              "paper", "cli"]
ROLE = re.compile(r":(?:func|class|mod|meth|attr|data|obj|exc):`(~?)([\w.]+)(\(\))?`")


def _public() -> dict[str, str]:
    """Every public object's dotted names (owner path, and the flat or short spellings) →
    the documented path ``jaxscale.<namespace>.<name>``."""
    out: dict[str, str] = {}
    for ns in NAMESPACES:
        for n in importlib.import_module(f"jaxscale.{ns}").__all__:
            out.setdefault(f"jaxscale.{ns}.{n}", f"jaxscale.{ns}.{n}")
            out.setdefault(f"jaxscale.{n}", f"jaxscale.{ns}.{n}")
            out.setdefault(n, f"jaxscale.{ns}.{n}")
    for ns in NAMESPACES:
        out[f"jaxscale.{ns}"] = f"jaxscale.{ns}"
    return out


class CrossRefRoles(griffe.Extension):
    def __init__(self) -> None:
        self.public = _public()

    def _link(self, m: re.Match, here: str) -> str:
        tilde, target, call = m.group(1), m.group(2), m.group(3) or ""
        shown = (target.rsplit(".", 1)[-1] if tilde else target) + call
        ns = here.split(".")[1] if here.count(".") >= 1 else ""
        full = self.public.get(f"jaxscale.{ns}.{target}") or self.public.get(target)
        if full is None:
            # a public method or attribute of a public class: link to its class
            head, _, tail = target.rpartition(".")
            owner = self.public.get(f"jaxscale.{ns}.{head}") or self.public.get(head)
            if owner is not None and owner.count(".") == 2 and tail and not tail.startswith("_"):
                return f"[`{shown}`][{owner}.{tail}]"
            return f"`{shown}`"
        return f"[`{shown}`][{full}]"

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None and ":" in obj.docstring.value:
            here = obj.path
            obj.docstring.value = ROLE.sub(lambda m: self._link(m, here), obj.docstring.value)
