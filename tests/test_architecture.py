"""The package's shape: layers that import only downwards, packages entered by their front
door, private names kept private, no module named like a public function, none too long.

The contract is data (:data:`LAYERS`): every module of ``src/cablecap`` (packages walked
with ``rglob``) belongs to one layer, and a module may import the modules of its own layer
and of the layers below it, never above. Each check is shown to fail on a planted case.
"""

from __future__ import annotations

import ast
import pkgutil
from pathlib import Path

import cablecap

SRC = Path(cablecap.__file__).parent

#: The layers, lowest first: data flows from the model through the dynamics and the sets
#: to the metrics, then to the studies built on them, then to figures, reports and the
#: command line. A module (or package) is named by its top-level name under ``cablecap``.
LAYERS: tuple[tuple[str, frozenset[str]], ...] = (
    (
        "foundation",
        frozenset(
            {"_errors", "_jax", "_json", "_minors", "_soa", "_progress", "_cache", "_version"}
            | {"registry"}
        ),
    ),
    (
        "model",
        frozenset(
            {"joints", "model", "_structure", "_choices", "_curve", "_design_space", "robots"}
            | {"shapes", "_values", "_stiffness"}
        ),
    ),
    ("model files", frozenset({"_xml", "caspr", "wirex", "modelfile", "_shapefile"})),
    ("compiled programs", frozenset({"_programs", "_batch"})),
    ("dynamics", frozenset({"multibody", "kinematics", "_distance", "_shape_distance"})),
    ("sets", frozenset({"sets", "bounds"})),
    (
        "metrics",
        frozenset(
            {"metrics", "tension_distribution", "controllable_speed", "interference"}
            | {"stiffness", "_acceleration_set"}
        ),
    ),
    (
        "studies",
        frozenset(
            {"grid", "workspace", "store", "paths", "timeopt", "simulation", "validate"}
            | {"motion", "design", "tracking", "braking", "_phase_plane", "_line_drive"}
            | {"_braking_passes", "_braking_polish"}
        ),
    ),
    ("output", frozenset({"plot", "report", "_design_report"})),
    ("command line", frozenset({"cli", "__main__"})),
)

#: The package's front door re-exports from every layer.
FACADE = "__init__"


def _layer_of() -> dict[str, int]:
    return {name: k for k, (_, names) in enumerate(LAYERS) for name in names}


def _dotted(path: Path, root: Path) -> tuple[list[str], bool]:
    """``cablecap.a.b`` of a file under ``root`` (the ``cablecap`` folder) as parts, and
    whether it is a package's ``__init__``."""
    parts = ["cablecap", *path.relative_to(root).with_suffix("").parts]
    is_init = parts[-1] == "__init__"
    return (parts[:-1] if is_init else parts), is_init


def _imports(path: Path, root: Path) -> list[tuple[int, list[str], list[str]]]:
    """``(line, module parts, imported names)`` of every import of a cablecap module in the
    file, relative ones resolved (functions' lazy imports included)."""
    parts, is_init = _dotted(path, root)
    package = parts if is_init else parts[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                module = base + (node.module.split(".") if node.module else [])
            elif (node.module or "").split(".")[0] == "cablecap":
                module = (node.module or "").split(".")
            else:
                continue
            found.append((node.lineno, module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "cablecap":
                    found.append((node.lineno, alias.name.split("."), []))
    return found


def _is_module(parts: list[str], root: Path) -> bool:
    folder = root.joinpath(*parts[1:])
    return folder.with_suffix(".py").exists() or (folder / "__init__.py").exists()


def _targets(module: list[str], names: list[str], root: Path) -> list[list[str]]:
    """The modules an import reaches: ``from cablecap import design`` reaches
    ``cablecap.design``, ``from cablecap.design import Design`` reaches it too."""
    subs = [module + [n] for n in names if _is_module(module + [n], root)]
    return subs or [module]


def layer_violations(root: Path) -> list[str]:
    """Imports that go up the layers, modules in no layer, and imports of another
    package's private modules."""
    layer = _layer_of()
    found = []
    for path in sorted(root.rglob("*.py")):
        parts, _ = _dotted(path, root)
        where = f"{path.relative_to(root)}"
        top = parts[1] if len(parts) > 1 else FACADE
        if top != FACADE and top not in layer:
            found.append(f"{where}: module {top!r} is in no layer")
            continue
        for line, module, names in _imports(path, root):
            for target in _targets(module, names, root):
                if len(target) < 2:
                    continue
                used = target[1]
                if top != FACADE:
                    if used not in layer:
                        found.append(f"{where}:{line} imports {used!r}, in no layer")
                    elif layer[used] > layer[top]:
                        found.append(
                            f"{where}:{line} imports {used!r} ({LAYERS[layer[used]][0]}) "
                            f"from the {LAYERS[layer[top]][0]} layer"
                        )
                private = next((p for p in target[2:] if p.startswith("_")), None)
                if private is not None and parts[:2] != target[:2]:
                    found.append(f"{where}:{line} imports {'.'.join(target)} from outside")
    return found


def private_imports(path: Path, root: Path) -> list[str]:
    """``from .x import _name`` and ``x._name`` for cablecap modules ``x``, across module
    boundaries (private helper modules such as ``_soa`` may be imported whole: their
    public names are the interface)."""
    modules: dict[str, list[str]] = {}
    found = []
    where = f"{path.relative_to(root)}"
    for line, module, names in _imports(path, root):
        for name in names:
            if _is_module(module + [name], root):
                modules[name] = module + [name]
            elif name.startswith("_") and not name.startswith("__"):
                found.append(f"{where}:{line} imports {name}")
    for node in ast.walk(ast.parse(path.read_text())):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
            and not _is_module(modules[node.value.id] + [node.attr], root)
        ):
            found.append(f"{where}:{node.lineno} uses {node.value.id}.{node.attr}")
    return found


#: The longest a module may be: past it, a module has seams to split along.
MAX_LINES = 700


def long_modules(root: Path) -> list[str]:
    return [
        f"{path.relative_to(root)}: {n} lines"
        for path in sorted(root.rglob("*.py"))
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    ]


def test_every_module_is_in_a_layer_and_imports_only_downwards() -> None:
    assert layer_violations(SRC) == []


def test_no_module_uses_another_modules_private_names() -> None:
    found = [hit for path in sorted(SRC.rglob("*.py")) for hit in private_imports(path, SRC)]
    assert found == []


def test_no_module_is_longer_than_the_limit() -> None:
    assert long_modules(SRC) == []


def test_no_module_is_named_like_a_public_name_of_the_package() -> None:
    modules = {m.name for m in pkgutil.iter_modules(cablecap.__path__)}
    clashes = sorted(
        name for name in cablecap.__all__ if name in modules and callable(getattr(cablecap, name))
    )
    assert clashes == []
    assert not hasattr(cablecap, "_SHADOWED")


def _plant(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / "cablecap" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "cablecap"


def test_the_checks_find_what_is_planted(tmp_path: Path) -> None:
    """Each check can fail: an upward import, an unplaced module, another package's private
    module, both forms of a private name, a long module."""
    root = _plant(
        tmp_path,
        {
            "__init__.py": "",
            "model.py": "from .plot import metric_map\n",
            "stray.py": "x = 1\n",
            "cli/__init__.py": "from ..design._kernels import metric\n",
            "design/__init__.py": "from ._kernels import metric\n",
            "design/_kernels.py": (
                "from .. import sets\nfrom ..sets import _subsets\nx = sets._flat\n"
            ),
            "sets.py": "\n" * (MAX_LINES + 1),
            "plot.py": "",
        },
    )
    assert layer_violations(root) == [
        "cli/__init__.py:1 imports cablecap.design._kernels from outside",
        "model.py:1 imports 'plot' (output) from the model layer",
        "stray.py: module 'stray' is in no layer",
    ]
    kernels = root / "design" / "_kernels.py"
    assert private_imports(kernels, root) == [
        "design/_kernels.py:2 imports _subsets",
        "design/_kernels.py:3 uses sets._flat",
    ]
    assert private_imports(root / "design" / "__init__.py", root) == []
    assert long_modules(root) == [f"sets.py: {MAX_LINES + 1} lines"]
