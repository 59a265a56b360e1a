"""The bad-input corpus (tests/data/bad/): every case raises the project's own exception
with a message naming the culprit; on the CLI, exit code 2 and one line, no traceback."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import cablecap
from cablecap import CablecapError, InputError, LoadError, ModelError

BAD = Path(__file__).parent / "data" / "bad"
CASES = tomllib.loads((BAD / "cases.toml").read_text())["case"]
ERRORS = {"LoadError": LoadError, "ModelError": ModelError, "InputError": InputError}


def test_the_corpus_is_large_enough() -> None:
    assert len(CASES) >= 30
    for case in CASES:
        assert (BAD / case["file"]).exists(), case["file"]


@pytest.mark.parametrize("case", CASES, ids=[c["file"] for c in CASES])
def test_corpus_file_is_refused(case: dict) -> None:
    """A case marked ``strict`` is a model warning: it loads with the warning, and strict
    loading refuses it."""
    strict = case.get("strict", False)
    if strict:
        with pytest.warns(cablecap.ModelWarning, match=case["match"]):
            cablecap.load(BAD / case["file"])
    with pytest.raises(ERRORS[case["error"]]) as info:
        cablecap.load(BAD / case["file"], strict=strict)
    message = str(info.value)
    assert case["match"].lower() in message.lower(), message
    assert "\n" not in message.strip() or case["file"].endswith(".toml")


def test_hostile_xml_reads_no_file() -> None:
    with pytest.raises(LoadError) as info:
        cablecap.load(BAD / "xxe_bodies.xml")
    hostname = Path("/etc/hostname")
    if hostname.exists() and hostname.read_text().strip():
        assert hostname.read_text().strip() not in str(info.value)


ROBOT = cablecap.robots.paper_planar()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: cablecap.seacm(ROBOT, [0.0, np.nan]), "not finite"),
        (lambda: cablecap.seacm(ROBOT, [0.0, np.inf]), "not finite"),
        (lambda: cablecap.seacm(ROBOT, [0.0, 1.0, 2.0]), "d = 2"),
        (lambda: cablecap.kappa(ROBOT, np.zeros((3, 5))), "d = 2"),
        (lambda: cablecap.seacm(ROBOT, "abc"), "q"),
        (lambda: cablecap.make_grid(ROBOT, {"q1": (0, 1, 0), "q2": (0, 1, 0.1)}), "step"),
        (lambda: cablecap.make_grid(ROBOT, {"q1": (0, 1, -0.1), "q2": (0, 1, 0.1)}), "step"),
        (lambda: cablecap.make_grid(ROBOT, {"q1": (0, 1, 1e-5), "q2": (0, 1, 1e-5)}), "poses"),
        (lambda: cablecap.make_grid(ROBOT, {"q1": (0, 1, 1e-12), "q2": (0, 1, 0.1)}), "q1"),
        (lambda: cablecap.make_grid(ROBOT, {"q1": (0, np.nan, 0.1), "q2": (0, 1, 0.1)}), "q1"),
        (lambda: cablecap.make_grid(ROBOT, {"q3": (0, 1, 0.1)}), "q3"),
        (lambda: cablecap.acm(ROBOT, [0, 1], [0, 1], desired=np.zeros((2, 3))), "desired"),
        (lambda: cablecap.evaluate(ROBOT, [0, 1], ("speed",)), "speed"),
    ],
)
def test_bad_arguments(call, match: str) -> None:
    with pytest.raises(CablecapError, match=match):
        call()


@pytest.mark.parametrize(
    "args",
    [
        ["pose", "paper-planar", "--q", "0,1,2"],
        ["pose", "paper-planar", "--q", "0,nan"],
        ["pose", str(BAD / "zero_mass.toml"), "--q", "0"],
        ["pose", str(BAD / "xxe_bodies.xml"), "--q", "0"],
        ["workspace", "paper-planar", "--axis", "q1=0:1:0", "--fix", "q2=0", "--out", "x.nc"],
    ],
)
def test_cli_one_line_exit_2(args: list[str], tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "cablecap", *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 2, run.stderr
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, run.stderr
    assert "Traceback" not in run.stderr
