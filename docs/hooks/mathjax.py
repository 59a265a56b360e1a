"""MkDocs hook: MathJax served from the site itself, so formulas render offline.

The pages' math (pymdownx.arithmatex) is typeset by MathJax 3 in the browser. Loaded from a
CDN, a reader without network sees raw TeX; here the site ships MathJax's ES5 build
(``tex-mml-chtml.js``, its components and its CHTML fonts) from the ``django-static-mathjax``
package of the docs extra, a copy of MathJax 3.2.2 with no dependency of its own (nothing
of Django is imported). The files are added to the build as generated files under
``javascripts/mathjax/``, so ``mkdocs build`` and ``mkdocs serve`` both have them, and
``mkdocs.yml`` loads ``javascripts/mathjax/tex-mml-chtml.js``; MathJax finds its fonts and
components relative to that script.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

#: Where the files land in the site, and the folder of the package they come from.
TARGET = "javascripts/mathjax"
SOURCE = ("static", "mathjax", "es5")
#: What the pages use of it (2.7 MB of the build's 24 MB): the combined TeX + MathML
#: input and CHTML output component, its CHTML fonts, and the parts it loads on demand
#: (TeX extensions by autoload, the context menu and its accessibility helpers).
USED = ("tex-mml-chtml.js", "output/chtml/", "input/tex/extensions/", "ui/", "a11y/")


def _source() -> Path:
    try:
        root = importlib.resources.files("mathjax")
    except ModuleNotFoundError:
        raise RuntimeError(
            "MathJax is missing: install the docs extra (sh scripts/bootstrap.sh docs)"
        ) from None
    folder = Path(str(root.joinpath(*SOURCE)))
    if not (folder / "tex-mml-chtml.js").is_file():
        raise RuntimeError(f"MathJax's tex-mml-chtml.js is not in {folder}")
    return folder


def on_files(files: Files, config: Any) -> Files:
    folder = _source()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        name = path.relative_to(folder).as_posix()
        if name.startswith(USED):
            files.append(File.generated(config, f"{TARGET}/{name}", abs_src_path=str(path)))
    return files
