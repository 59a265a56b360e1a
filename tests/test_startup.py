"""What ``import cablecap`` costs and promises: no heavy module until it is used, every
public name still there (PEP 562 lazy attributes), ``cablecap --version``."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys

from typer.testing import CliRunner

import cablecap
from cablecap.cli import app

HEAVY = ("xarray", "dask", "distributed", "matplotlib", "zarr", "netCDF4", "scipy.optimize")


def python(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_import_loads_no_heavy_module() -> None:
    out = python(f"import cablecap, sys; print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    assert out == "[]"


def test_pose_command_loads_no_heavy_data_module() -> None:
    """``cablecap pose`` needs JAX and the kernels, not xarray, dask, matplotlib, zarr or
    scipy.optimize (0.3 s of imports: only the bounds of many-DoF robots use it)."""
    out = python(
        "import sys; from cablecap.cli import app; "
        "app(['--no-cache', 'pose', 'paper-planar', '--q', '0,150', '--deg'], "
        "standalone_mode=False); "
        "print(sorted(m for m in ('xarray', 'dask', 'matplotlib', 'zarr', 'scipy.optimize') "
        "if m in sys.modules))"
    )
    assert out.splitlines()[-1] == "[]", out


def test_every_public_name_resolves() -> None:
    for name in cablecap.__all__:
        assert getattr(cablecap, name) is not None, name
    assert set(cablecap.__all__) <= set(dir(cablecap))
    namespace: dict = {}
    exec("from cablecap import *", namespace)
    assert set(cablecap.__all__) <= set(namespace)
    assert isinstance(cablecap.robots.paper_planar(), cablecap.Robot)


def test_public_functions_stay_functions_after_every_submodule_is_imported() -> None:
    """No submodule shares a public function's name, so importing every submodule (which
    sets the package attribute of each submodule's name) leaves the functions in place."""
    out = python(
        "import importlib, pkgutil, types, cablecap;"
        "[importlib.import_module('cablecap.' + m.name)"
        " for m in pkgutil.iter_modules(cablecap.__path__) if m.name != '__main__'];"
        "print([type(getattr(cablecap, n)).__name__"
        " for n in ('dynamics', 'mcs', 'simulate', 'tensions')],"
        " isinstance(cablecap.sets, types.ModuleType))"
    )
    assert out == "['function', 'function', 'function', 'function'] True"


def test_unknown_attribute() -> None:
    try:
        cablecap.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("cablecap.no_such_name resolved")


def test_version() -> None:
    assert cablecap.__version__ == importlib.metadata.version("cablecap")
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"cablecap {cablecap.__version__}\n"
