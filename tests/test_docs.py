"""The documentation site's sources: its code runs, its references cover the package.

The full build (``mkdocs build --strict``, every gallery example executed) is a step of
``.ci/run``; these tests check, in seconds and without MkDocs, what the build cannot: that
the Python blocks of the hand-written pages run and print what their comments say, that
every public module has an API page in the navigation, and that the generated command-line
reference covers every command and option of the typer app.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import itertools
import pkgutil
import re
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer
from scipy.spatial import ConvexHull

import cablecap
from cablecap.cli import app

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: Public modules documented elsewhere than under api/: the CLI has its generated page.
NOT_IN_API = {"cli": "docs/cli.md"}


def _python_blocks(page: Path) -> list[str]:
    """The page's ```python blocks, less those about files the reader must supply."""
    blocks = re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M)
    return [b for b in blocks if "path/to/" not in b]


def test_your_robot_page_runs_as_written(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # the page says: run from the repository root
    blocks = _python_blocks(DOCS / "your-robot.md")
    assert len(blocks) == 4, "a block was added or removed: update what this test checks"
    ns: dict = {}
    printed = []
    for k, block in enumerate(blocks):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(block, f"your-robot.md, block {k + 1}", "exec"), ns)
        printed.append(out.getvalue().splitlines())
        if k == 0:
            # What the comments promise; 141.91 rad/s^2 is the paper's (Section 5.2).
            assert printed[0][0] == "('q1', 'q2') ('rad', 'rad')"
            assert round(float(cablecap.seacm(ns["robot"], ns["q"])), 2) == 141.91
        if k == 1:
            assert all(c.f_max == 500.0 for c in ns["stronger"].cables)
            assert ns["flat"].gravity == (0.0, 0.0, 0.0)
        if k == 2:
            assert printed[2][0] == "('x', 'z') ('m', 'm')"
            _check_point_mass(ns["robot"])
    # The grid block: 10 deg steps over a full turn on each of the two joints.
    assert printed[3][0] == "('q1', 'q2') (36, 36)"
    assert float(printed[3][1]) == pytest.approx(float(ns["ds"].sw.mean()))


def _check_point_mass(robot: cablecap.Robot) -> None:
    """The page's point mass against an independent construction of its SEACM: for a point
    mass M = m I, so A_a(q, 0) = {sum_i f_i u_i / m + g}, u_i the unit vector from the mass
    to anchor i; its corners (every f_i at 0 or f_max) go to ConvexHull, and the SEACM is
    the smallest distance from the origin to a facet line (eq. 9)."""
    q = np.array([[0.0, 0.0], [0.9, 0.9]])
    anchors = np.array([c.attachments[0].location for c in robot.cables])[:, [0, 2]]
    f_max = np.array([c.f_max for c in robot.cables])
    mass = robot.links[0].mass
    g = np.asarray(robot.gravity)[[0, 2]]
    want = []
    for p in q:
        u = anchors - p
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        corners = np.array(
            [(np.array(s) * f_max) @ u / mass + g for s in itertools.product((0, 1), repeat=3)]
        )
        eq = ConvexHull(corners).equations  # n . a + offset <= 0 inside, |n| = 1
        want.append(np.min(-eq[:, 2]))
    np.testing.assert_allclose(cablecap.seacm(robot, q), want, rtol=1e-9)


def test_every_public_module_has_an_api_page() -> None:
    nav = (ROOT / "mkdocs.yml").read_text()
    public = [m.name for m in pkgutil.iter_modules(cablecap.__path__) if not m.name.startswith("_")]
    assert "metrics" in public
    for name in public:
        if name in NOT_IN_API:
            assert (ROOT / NOT_IN_API[name]).exists()
            continue
        page = DOCS / "api" / f"{name}.md"
        assert page.exists(), f"cablecap.{name} has no API page docs/api/{name}.md"
        assert f"::: cablecap.{name}" in page.read_text()
        assert f"api/{name}.md" in nav, f"docs/api/{name}.md is not in mkdocs.yml's nav"


def _load_hook() -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(
        "cli_reference", DOCS / "hooks" / "cli_reference.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_reference_covers_every_command_and_option() -> None:
    hook = _load_hook()
    page = hook.on_page_markdown("# Command line\n\n" + hook.MARKER + "\n", page=None)
    assert hook.MARKER not in page
    # The page's title is its only level-1 heading; the commands are sections below it.
    assert [line for line in page.splitlines() if line.startswith("# ")] == ["# Command line"]
    # Below it: the program with its global options, then a section per command.
    group = typer.main.get_command(app)
    assert isinstance(group.commands, dict) and group.commands
    sections = {"cablecap": group, **{f"cablecap {n}": c for n, c in group.commands.items()}}
    for title, command in sections.items():
        heading = "## " if command is group else "### "
        parts = page.split(f"\n{heading}`{title}`\n", 1)
        assert len(parts) == 2, f"no section for `{title}`"
        body = parts[1].split("\n### ", 1)[0]
        for param in command.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("-"):
                    assert f"`{opt}" in body, f"`{title}`: {opt} is not documented"


def test_docstring_extension_links_roles_and_moves_prose() -> None:
    griffe = pytest.importorskip("griffe")  # the docs extra
    spec = importlib.util.spec_from_file_location(
        "griffe_docstrings", DOCS / "hooks" / "griffe_docstrings.py"
    )
    assert spec is not None and spec.loader is not None
    ext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext)
    pkg = griffe.load(
        "cablecap",
        search_paths=[str(ROOT / "src")],
        extensions=griffe.load_extensions(ext.CablecapDocstrings),
    )

    def objects(obj: Any) -> list[Any]:
        out = [obj]
        for member in obj.members.values():
            if not member.is_alias:
                out += objects(member)
        return out

    texts = {o.path: o.docstring.value for o in objects(pkg) if o.docstring is not None}
    left = {p: ext.ROLE.findall(t) for p, t in texts.items() if ext.ROLE.search(t)}
    assert not left, f"Sphinx roles left in docstrings: {left}"
    # A role names a module-relative target, an alias re-exported by the package, or a
    # private object (plain code: no page documents it).
    vertices = '<autoref identifier="cablecap.sets.vertices" optional>'
    assert vertices in texts["cablecap.plot._sets.acceleration_set"]  # defined there
    robot = '<autoref identifier="cablecap.model.Robot" optional><code>Robot</code></autoref>'
    assert robot in texts["cablecap.caspr"]
    assert (
        '<autoref identifier="cablecap.controllable_speed.mcs" optional>'
        in texts["cablecap.controllable_speed.mcs_region"]
    )
    # `name : prose` entries: the name alone, the prose indented below it as a description.
    lines = texts["cablecap.controllable_speed.mcs"].splitlines()
    k = lines.index("seacm, kappa")
    assert lines[k + 1].startswith("    array, shape (n_1, ..., n_k)")


def test_math_renders_offline() -> None:
    """The site loads no script from another host (MathJax from a CDN left every formula
    as raw TeX without network): MathJax comes from the docs extra, through the hook."""
    config = (ROOT / "mkdocs.yml").read_text()
    scripts = config.split("extra_javascript:")[1].split("\n\n")[0]
    assert "javascripts/mathjax/tex-mml-chtml.js" in scripts
    assert "http://" not in scripts and "https://" not in scripts, scripts
    assert "docs/hooks/mathjax.py" in config
    mathjax = pytest.importorskip("mathjax")  # django-static-mathjax, the docs extra
    hook = importlib.util.spec_from_file_location("mathjax_hook", DOCS / "hooks" / "mathjax.py")
    assert hook is not None and hook.loader is not None
    module = importlib.util.module_from_spec(hook)
    hook.loader.exec_module(module)
    folder = module._source()
    assert Path(mathjax.__file__).parent in folder.parents
    for used in module.USED:
        assert (folder / used).exists(), used
