"""MkDocs hook: the command-line reference, generated from the typer app at build time.

``cli.md`` holds the marker ``<!-- cli-reference -->``; this hook replaces it with the
Markdown that ``typer cablecap.cli utils docs`` writes, run with the interpreter that runs
MkDocs, so the page always describes the installed CLI and is never copied by hand.
(mkdocs-typer2's in-process engine does not support typer >= 0.29's own option classes,
and its subprocess engine leaves the page empty when the command fails; here a failure
stops the build.)
"""

from __future__ import annotations

import subprocess
import sys
from typing import Any

MARKER = "<!-- cli-reference -->"


def _reference() -> str:
    done = subprocess.run(
        [sys.executable, "-m", "typer", "cablecap.cli", "utils", "docs", "--name", "cablecap"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"typer cablecap.cli utils docs failed:\n{done.stderr}")
    # One heading level down: the page's own title is the only level-1 heading.
    lines = done.stdout.splitlines()
    return "\n".join("#" + line if line.startswith("#") else line for line in lines)


def on_page_markdown(markdown: str, page: Any, **kwargs: Any) -> str:
    if MARKER not in markdown:
        return markdown
    return markdown.replace(MARKER, _reference())
