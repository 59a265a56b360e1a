"""Griffe extension: Sphinx cross-reference roles in cablecap's docstrings become links.

The docstrings say ``:func:`mcs```, ``:class:`~cablecap.Robot``` or
``:data:`cablecap.joints.JOINT_TYPES```, as Sphinx would. mkdocstrings reads Markdown, so
each role is rewritten, once the package is loaded, to an autorefs link to the object's
canonical path (resolved like Sphinx: relative to the documented object, then its module,
then the package), or to plain code when the target is private or outside cablecap. The
links are *optional* autorefs: an object that no page renders is shown as code instead of
failing the strict build, so a docstring never has to change for the site.
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterator
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|data|mod|meth|attr|exc|obj|const):`(~?)\.?([^`]+)`")
#: A numpy-style ``name : type`` line: what follows the colon is rendered as a type, as
#: text, where a link's HTML would show escaped; roles there become plain names.
TYPED_LINE = re.compile(r"^\s*\**\w[\w, *]*\s:\s")


def _objects(obj: griffe.Object) -> Iterator[griffe.Object]:
    yield obj
    for member in obj.members.values():
        if not member.is_alias:  # re-exports are documented where they are defined
            yield from _objects(member)  # type: ignore[arg-type]


def _canonical(pkg: griffe.Module, obj: griffe.Object, target: str) -> str | None:
    """The canonical path of ``target`` as seen from ``obj``'s docstring, or None."""
    if target == pkg.path or target.startswith(pkg.path + "."):
        candidates = [target]
    else:
        scopes = [obj.path] if obj.is_class or obj.is_module else []
        if obj.parent is not None and obj.parent.is_class:
            scopes.append(obj.parent.path)
        scopes += [obj.module.path, pkg.path]
        candidates = [f"{scope}.{target}" for scope in dict.fromkeys(scopes)]
    for path in candidates:
        try:
            found = pkg if path == pkg.path else pkg[path.removeprefix(pkg.path + ".")]
            return str(found.canonical_path)
        except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            continue
    return None


def _rewrite(pkg: griffe.Module, obj: griffe.Object, text: str) -> str:
    def link(match: re.Match[str]) -> str:
        short, target = match.group(1) == "~", match.group(2)
        name = target.rsplit(".", 1)[-1] if short else target
        path = _canonical(pkg, obj, target)
        if path is None or any(part.startswith("_") for part in path.split(".")):
            return f"`{name}`"
        return f'<autoref identifier="{path}" optional><code>{html.escape(name)}</code></autoref>'

    def plain(match: re.Match[str]) -> str:
        return match.group(2).rsplit(".", 1)[-1] if match.group(1) == "~" else match.group(2)

    lines = text.split("\n")
    return "\n".join(
        ROLE.sub(plain if typed else link, line)
        for line, typed in zip(lines, _typed(lines), strict=True)
    )


def _typed(lines: list[str]) -> list[bool]:
    """Which lines griffe renders as a type: ``name : type`` lines anywhere, and in a
    Returns (Yields, Receives) section the first line of each entry (a bare type)."""
    out, returns, indent = [], False, 0
    for k, line in enumerate(lines):
        below = lines[k + 1].strip() if k + 1 < len(lines) else ""
        margin = len(line) - len(line.lstrip())
        if below and set(below) == {"-"}:  # a section title, underlined
            returns, indent = line.strip() in ("Returns", "Yields", "Receives"), margin
            out.append(False)
            continue
        entry = returns and bool(line.strip()) and margin == indent and set(line.strip()) != {"-"}
        out.append(entry or bool(TYPED_LINE.match(line)))
    return out


class SphinxRoles(griffe.Extension):
    """Rewrite ``:role:`target``` in every docstring of the loaded package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        for obj in _objects(pkg):
            if obj.docstring is not None:
                obj.docstring.value = _rewrite(pkg, obj, obj.docstring.value)
