"""Griffe extension: cablecap's docstrings as the API pages should read them.

Two idioms of the docstrings, rewritten once the package is loaded (no file changes):

- Sphinx cross-reference roles (``:func:`mcs```, ``:class:`~cablecap.Robot```,
  ``:data:`cablecap.joints.JOINT_TYPES```) become autorefs links to the target's canonical
  path, resolved like Sphinx: from the documented object, its class, its module, then the
  package. Private or unknown targets become code. The links are *optional* autorefs: an
  object that no page renders shows as code instead of failing the strict build.
- Parameter and attribute entries are written ``name : what it is, its shape, its
  meaning``: prose, where numpydoc puts a type. griffe would show it in the type column,
  in code font; it is moved to the description (the type comes from the signature).
  A Returns entry's first line is its type to griffe: roles there become plain names,
  since a link's HTML would show escaped.
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterator
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|data|mod|meth|attr|exc|obj|const):`(~?)\.?([^`]+)`")
#: ``name : text`` (also ``a, b : text``), the first line of a numpy-style entry.
ENTRY = re.compile(r"^(\s*)(\**\w[\w, *]*?)\s:\s(.*)$")
NAMED = ("Parameters", "Other Parameters", "Attributes")
RETURNS = ("Returns", "Yields", "Receives")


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
        canonical = _lookup(pkg, path)
        if canonical is not None:
            return _public(pkg, canonical)
    return None


def _lookup(pkg: griffe.Module, path: str) -> str | None:
    """The canonical path of the object at ``path``, or None."""
    try:
        found = pkg if path == pkg.path else pkg[path.removeprefix(pkg.path + ".")]
        return str(found.canonical_path)
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def _public(pkg: griffe.Module, canonical: str) -> str:
    """Where a page documents the object defined at ``canonical``: an object defined in a
    package's private module (``cablecap.sets._vertices.vertices``) is documented where
    the package re-exports it (``cablecap.sets.vertices``)."""
    parts = canonical.split(".")
    private = next((k for k, part in enumerate(parts) if part.startswith("_")), None)
    if private is None or private == len(parts) - 1:
        return canonical
    public = ".".join([*parts[:private], parts[-1]])
    return public if _lookup(pkg, public) == canonical else canonical


def _sections(lines: list[str]) -> Iterator[tuple[str, int]]:
    """Per line: the title of the numpy section it is in ("" before any) and its margin."""
    title, margin = "", 0
    for k, line in enumerate(lines):
        below = lines[k + 1].strip() if k + 1 < len(lines) else ""
        if below and set(below) == {"-"} and line.strip():  # a title, underlined
            title, margin = line.strip(), len(line) - len(line.lstrip())
        yield title, margin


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
    out = []
    for line, (title, margin) in zip(lines, _sections(lines), strict=True):
        entry = bool(line.strip()) and len(line) - len(line.lstrip()) == margin
        words = ENTRY.match(line) if entry and title in NAMED else None
        if words:
            indent, names, prose = words.groups()
            out += [indent + names, indent + "    " + ROLE.sub(link, prose)]
        elif entry and title in RETURNS and set(line.strip()) != {"-"}:
            out.append(ROLE.sub(plain, line))
        else:
            out.append(ROLE.sub(link, line))
    return "\n".join(out)


class CablecapDocstrings(griffe.Extension):
    """Rewrite every docstring of the loaded package (see the module docstring)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        for obj in _objects(pkg):
            if obj.docstring is not None:
                obj.docstring.value = _rewrite(pkg, obj, obj.docstring.value)
