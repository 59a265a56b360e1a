"""scripts/bootstrap.sh, which the README's two set-up commands and CI call, finds a
Python >= 3.12 the way a fresh machine offers one: on PATH, or under pyenv with shims that
fail when their version is not selected. ``--which`` prints the choice and installs
nothing, so these tests run it on a PATH and a pyenv tree made of stubs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "bootstrap.sh"
#: What the script needs besides the interpreters: sh, find, grep, sort, sed, cksum.
SYSTEM_PATH = "/usr/bin:/bin"


def _stub(path: Path, body: str) -> Path:
    """An executable that behaves like a broken or too-old interpreter."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(0o755)
    return path


def _link(path: Path) -> Path:
    """``path`` a symlink to this (>= 3.12) interpreter."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.symlink_to(sys.executable)
    return path


def _bootstrap(
    tmp_path: Path, bin_dir: Path, *args: str, **env: str
) -> subprocess.CompletedProcess[str]:
    """The script run from a copy in an empty clone under ``tmp_path`` (it works in the
    clone it sits in: never this repository's .venv)."""
    clone = tmp_path / "clone"
    (clone / "scripts").mkdir(parents=True, exist_ok=True)
    (clone / "scripts" / "bootstrap.sh").write_text(SCRIPT.read_text())
    base = {"PATH": f"{bin_dir}:{SYSTEM_PATH}", "HOME": str(tmp_path / "home")}
    return subprocess.run(
        ["sh", str(clone / "scripts" / "bootstrap.sh"), *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=base | env,
        cwd=tmp_path,
    )


def _which(tmp_path: Path, bin_dir: Path, **env: str) -> subprocess.CompletedProcess[str]:
    return _bootstrap(tmp_path, bin_dir, "--which", **env)


@pytest.fixture
def machine(tmp_path: Path) -> tuple[Path, Path]:
    """This machine kind: python3 too old, a pyenv shim python3.12 that answers "command
    not found"; under pyenv a broken 3.13, a 3.11 and a working 3.12."""
    bin_dir = tmp_path / "bin"
    _stub(bin_dir / "python3", "exit 1")  # runs, but reports < 3.12
    _stub(bin_dir / "python3.12", 'echo "pyenv: python3.12: command not found" >&2; exit 127')
    root = tmp_path / "pyenv"
    _stub(root / "versions/3.13.0/bin/python3.13", "exit 127")
    _stub(root / "versions/3.11.7/bin/python3.11", "exit 1")
    _link(root / "versions/3.12.1/bin/python3.12")
    return bin_dir, root


def test_finds_the_pyenv_python_past_failing_shims(tmp_path: Path, machine) -> None:
    bin_dir, root = machine
    run = _which(tmp_path, bin_dir, PYENV_ROOT=str(root))
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == str(root / "versions/3.12.1/bin/python3.12")


def test_prefers_a_recent_python_on_path(tmp_path: Path, machine) -> None:
    bin_dir, root = machine
    (bin_dir / "python3").unlink()
    _link(bin_dir / "python3")
    run = _which(tmp_path, bin_dir, PYENV_ROOT=str(root))
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == str(bin_dir / "python3")


def test_cablecap_python_overrides_and_is_checked(tmp_path: Path, machine) -> None:
    bin_dir, root = machine
    chosen = _link(tmp_path / "elsewhere" / "python")
    run = _which(tmp_path, bin_dir, PYENV_ROOT=str(root), CABLECAP_PYTHON=str(chosen))
    assert run.returncode == 0 and run.stdout.strip() == str(chosen), run.stderr
    bad = _which(tmp_path, bin_dir, CABLECAP_PYTHON=str(bin_dir / "python3.12"))
    assert bad.returncode != 0 and "CABLECAP_PYTHON" in bad.stderr


def test_says_what_it_tried_when_nothing_fits(tmp_path: Path, machine) -> None:
    bin_dir, _ = machine
    run = _which(tmp_path, bin_dir, PYENV_ROOT=str(tmp_path / "no-pyenv"))
    assert run.returncode != 0 and run.stdout == ""
    assert "no Python >= 3.12 found" not in run.stderr  # --which only prints a choice
    setup = _bootstrap(tmp_path, bin_dir, PYENV_ROOT=str(tmp_path / "no-pyenv"))
    assert setup.returncode == 1
    assert "no Python >= 3.12 found" in setup.stderr and "CABLECAP_PYTHON" in setup.stderr
    assert not (tmp_path / "clone" / ".venv").exists()


def test_readme_setup_is_two_bootstrap_lines_and_ci_runs_the_second() -> None:
    """The README's block is what a user pastes: two lines, each complete (bootstrap,
    activate, run); .ci/run takes the second line from the README itself."""
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"\[start:setup\] -->\n```bash\n(.*?)```", readme, flags=re.S)
    assert block is not None
    lines = block.group(1).strip().splitlines()
    assert len(lines) == 2, lines
    main, tests = lines
    for line in lines:
        assert line.startswith("sh scripts/bootstrap.sh") and ". .venv/bin/activate" in line
    assert main.endswith("cablecap paper --out paper-out")
    assert tests.endswith("python -m pytest") and "test" in tests.split("&&")[0]
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'bash -c "$test_command"' in ci and "python -m pytest" not in ci.split("case")[0]
    # --quiet drops warnings below ERROR before --strict counts them: the build must not.
    (docs_build,) = [ln for ln in ci.splitlines() if ln.strip().endswith("mkdocs build --strict")]
    assert "--quiet" not in docs_build
