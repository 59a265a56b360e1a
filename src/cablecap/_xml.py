"""An XML file read safely (defusedxml: no entities, no external references) with each
element's line, so that every message points at the line it is about."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, ParseError

import defusedxml.ElementTree as _defused_et
from defusedxml import DefusedXmlException

from ._errors import LoadError, ModelError, ModelWarning
from ._values import Vec3


class _Refused(Exception):
    """Hostile content met by the parser: (line, why)."""

    def __init__(self, line: int, why: str) -> None:
        super().__init__(why)
        self.line = line
        self.why = why


class _LineRecordingParser(_defused_et.DefusedXMLParser):
    """defusedxml's ElementTree parser (entities and external references forbidden, a
    DOCTYPE allowed but never fetched) that also records each element's start line."""

    def __init__(self) -> None:
        super().__init__(forbid_dtd=False, forbid_entities=True, forbid_external=True)
        self.lines: dict[Element, int] = {}
        expat = self.parser
        start = expat.StartElementHandler

        def on_start(tag: str, attrs: Any) -> Element:
            el: Element = start(tag, attrs)
            self.lines[el] = expat.CurrentLineNumber
            return el

        expat.StartElementHandler = on_start

    # The handlers below replace defusedxml's (same names, so its __init__ installs ours)
    # to record the line and say why the content is refused.
    def defused_entity_decl(
        self,
        name: str,
        is_parameter_entity: bool,
        value: str | None,
        base: str | None,
        sysid: str | None,
        pubid: str | None,
        notation_name: str | None,
    ) -> None:
        kind = "parameter entity" if is_parameter_entity else "entity"
        if sysid or pubid:
            what = f"external {kind} {name!r} (SYSTEM {sysid!r})"
        else:
            what = f"internal {kind} {name!r}"
        raise _Refused(
            self.parser.CurrentLineNumber,
            f"refused {what}: model files may not declare XML entities (an external entity "
            f"can read local files, XXE; nested entities can expand to gigabytes, "
            f"'billion laughs'); nothing was expanded or read",
        )

    def defused_unparsed_entity_decl(
        self, name: str, base: str | None, sysid: str | None, pubid: str | None, notation: str
    ) -> None:
        raise _Refused(
            self.parser.CurrentLineNumber,
            f"refused unparsed entity {name!r} (SYSTEM {sysid!r}): model files may not "
            f"declare XML entities; nothing was read",
        )

    def defused_external_entity_ref_handler(
        self, context: str | None, base: str | None, sysid: str | None, pubid: str | None
    ) -> None:
        raise _Refused(
            self.parser.CurrentLineNumber,
            f"refused external reference {sysid!r}: model files may not pull in external "
            f"DTDs or entities; nothing was read",
        )


class XmlFile:
    """A parsed XML file: its root, the start line of each element, and error helpers."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            data = path.read_bytes()
        except OSError as e:
            raise LoadError(f"{path}: cannot read the file: {e.strerror or e}") from None
        parser = _LineRecordingParser()
        try:
            parser.feed(data)  # expat reads the UTF-8 byte-order mark if there is one
            root = parser.close()
        except _Refused as e:
            raise LoadError(f"{path}:{e.line}: hostile XML: {e.why}") from None
        except ParseError as e:
            line = e.position[0] if getattr(e, "position", None) else None
            where = f"{path}:{line}" if line else f"{path}"
            hint = (
                " (cablecap never reads a DTD or an external entity, and refuses entity "
                "declarations)"
                if "undefined entity" in str(e)
                else ""
            )
            raise LoadError(f"{where}: malformed XML: {e}{hint}") from None
        except DefusedXmlException as e:  # pragma: no cover - our handlers raise _Refused
            raise LoadError(f"{path}: hostile XML refused: {e}") from None
        self.root: Element = root
        self.lines = parser.lines

    def line(self, el: Element) -> int | None:
        return self.lines.get(el)

    def error(self, el: Element | None, msg: str) -> LoadError:
        line = self.line(el) if el is not None else None
        where = f"{self.path}:{line}" if line else f"{self.path}"
        return LoadError(f"{where}: {msg}")

    def child(self, el: Element, tag: str, what: str) -> Element:
        found = el.find(tag)
        if found is None:
            raise self.error(el, f"{what}: missing <{tag}>")
        return found

    def text(self, el: Element, tag: str, what: str) -> tuple[str, Element]:
        found = self.child(el, tag, what)
        text = (found.text or "").strip()
        if not text:
            raise self.error(found, f"{what}: <{tag}> is empty")
        return text, found

    def number(self, el: Element, tag: str, what: str) -> float:
        return self._converted(el, tag, what, float, "a number")

    def integer(self, el: Element, tag: str, what: str) -> int:
        return self._converted(el, tag, what, int, "an integer")

    def _converted[T](
        self, el: Element, tag: str, what: str, convert: Callable[[str], T], noun: str
    ) -> T:
        text, found = self.text(el, tag, what)
        try:
            return convert(text)
        except ValueError:
            raise self.error(found, f"{what}: <{tag}> is not {noun}: {text!r}") from None

    def numbers(self, el: Element, text: str, n: int | None, what: str) -> tuple[float, ...]:
        try:
            values = tuple(float(t) for t in text.replace(",", " ").split())
        except ValueError:
            raise self.error(el, f"{what}: expected numbers, got {text!r}") from None
        if n is not None and len(values) != n:
            raise self.error(el, f"{what}: expected {n} numbers, got {len(values)}: {text!r}")
        return values

    def vec3(self, el: Element, tag: str, what: str) -> Vec3:
        text, found = self.text(el, tag, what)
        x, y, z = self.numbers(found, text, 3, f"{what} <{tag}>")
        return (x, y, z)

    def build(self, el: Element, make: Callable[[], Any]) -> Any:
        """Call ``make()``; a ModelError from the model's validation gets file and line, and
        so does a :class:`ModelWarning` (raised as an error under strict loading)."""
        with warnings.catch_warnings(record=True) as caught:
            try:
                value = make()
            except (ModelError, ModelWarning) as e:
                raise self.error(el, str(e)) from None
        for w in caught:
            if issubclass(w.category, ModelWarning):
                where = str(self.error(el, str(w.message)))
                warnings.warn(w.category(where), stacklevel=2)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return value


def describe(el: Element) -> str:
    attrs = " ".join(f'{k}="{v}"' for k, v in el.attrib.items() if k in ("num", "name", "id"))
    return f"<{el.tag}{' ' + attrs if attrs else ''}>"
