"""The README's library example runs as written (so the documented API cannot drift)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_example_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "no python example in the README"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    # What the comments in the example promise.
    np.testing.assert_allclose(
        namespace["cablecap"].seacm(namespace["robot"], namespace["q"]), [141.91, 78.25], atol=5e-3
    )
    assert (tmp_path / "planar.nc").exists()
    # It prints what its comments say: each print's output is the text after its last ": ".
    printed = capsys.readouterr().out.splitlines()
    promised = [
        line.rsplit(": ", 1)[1]
        for line in blocks[0].splitlines()
        if line.startswith("print(") and "#" in line
    ]
    assert len(printed) == len(promised) == 6, printed
    for got, want in zip(printed, promised, strict=True):
        assert got.split() == want.split(), (got, want)


def test_readme_example_model_loads() -> None:
    import cablecap

    robot = cablecap.load(ROOT / "examples" / "two_link_planar.toml")
    got = cablecap.seacm(robot, np.deg2rad([0.0, 150.0]))
    assert round(float(got), 2) == 141.91  # published: Section 5.2
