"""The command line answers fast: every input error is found before JAX loads, and the long
commands show their progress on standard error, in plain text when it is not a terminal.

The bad inputs run in one real process (a fresh interpreter: JAX not yet imported) through
the console entry point, ``cablecap.cli.main``, one after the other: after each, the exit
code, standard error and whether ``jax`` is in ``sys.modules`` are recorded. A case that
imported JAX fails, and so would every later one, so the first failure is the culprit.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cablecap import robots, save
from robots_hybrid import hybrid

BAD = Path(__file__).parent / "data" / "bad"

PLANAR_AXES = ["--axis", "q1=-180:180:30", "--axis", "q2=-180:180:30", "--deg"]
REGION = ["--region", "q1=-10:10:5", "--region", "q2=140:160:5", "--deg"]
WAYPOINTS = ["--waypoints", "0,2.2;0.5,2.6", "--out", "t.nc"]

#: (id, arguments, fragments the one line must contain). Relative file names are in the
#: process's working folder (see ``results``).
CASES: list[tuple[str, list[str], list[str]]] = [
    # usage: click's own errors, as one line
    ("missing option", ["pose", "paper-planar"], ["--q"]),
    ("unknown option", ["pose", "paper-planar", "--q", "0,0", "--bogus"], ["--bogus"]),
    ("unknown command", ["posex"], ["posex"]),
    ("no command", ["--no-cache"], ["command"]),
    (
        "not an integer",
        ["workspace", "paper-planar", "--out", "x.nc", "--chunk", "abc"],
        ["--chunk"],
    ),
    # models
    ("unknown robot", ["pose", "no-such-robot", "--q", "0"], ["'no-such-robot'"]),
    (
        "malformed toml",
        ["pose", str(BAD / "toml_syntax.toml"), "--q", "0"],
        ["toml_syntax.toml", "9"],
    ),
    ("invalid toml", ["pose", str(BAD / "zero_mass.toml"), "--q", "0"], ["zero_mass.toml", "mass"]),
    ("typo in toml", ["pose", str(BAD / "toml_typo_link_key.toml"), "--q", "0"], ["'mas'"]),
    (
        "malformed xml",
        ["pose", str(BAD / "malformed_bodies.xml"), "--q", "0"],
        ["malformed_bodies"],
    ),
    ("hostile xml", ["pose", str(BAD / "xxe_bodies.xml"), "--q", "0"], ["entity"]),
    ("unknown file type", ["pose", str(BAD / "wrong_suffix.json"), "--q", "0"], ["wrong_suffix"]),
    ("unreadable model", ["pose", "folder.toml", "--q", "0"], ["folder.toml"]),
    ("bad force bounds", ["pose", "paper-planar", "--q", "0,0", "--f-min", "abc"], ["--f-min"]),
    ("bad gravity", ["pose", "paper-planar", "--q", "0,0", "--gravity", "0,1"], ["gravity"]),
    # metrics
    ("pose metric", ["pose", "paper-planar", "--q", "0,0", "--metrics", "seacn"], ["seacn"]),
    (
        "workspace metric",
        ["workspace", "paper-planar", *PLANAR_AXES, "--metrics", "kapa", "--out", "x.nc"],
        ["kapa"],
    ),
    # poses
    ("q too short", ["pose", "paper-spatial", "--q", "0.5,0.5,0.5,0,0"], ["--q", "6 values"]),
    ("q not a number", ["pose", "paper-planar", "--q", "1,abc"], ["--q", "'1,abc'"]),
    ("q not finite", ["pose", "paper-planar", "--q", "0,nan"], ["--q"]),
    (
        "negative cable diameter",
        ["pose", "paper-planar", "--q", "0,0", "--cable-diameter", "-0.01"],
        ["--cable-diameter", "-0.01"],
    ),
    (
        "pose figure suffix",
        ["pose", "paper-planar", "--q", "0,0", "--figure", "pose.jpg"],
        ["--figure", "pose.jpg"],
    ),
    # grids and the workspace's other options
    (
        "zero step",
        ["workspace", "paper-planar", "--axis", "q1=0:1:0", "--fix", "q2=0", "--out", "x.nc"],
        ["q1"],
    ),
    (
        "unknown axis",
        ["workspace", "paper-planar", "--axis", "q3=0:1:0.1", "--out", "x.nc"],
        ["q3"],
    ),
    (
        "bad axis syntax",
        ["workspace", "paper-planar", "--axis", "q1=0:1", "--out", "x.nc"],
        ["--axis"],
    ),
    ("output type", ["workspace", "paper-planar", *PLANAR_AXES, "--out", "x.csv"], ["--out"]),
    (
        "reduction",
        ["workspace", "paper-planar", *PLANAR_AXES, "--reduce", "q1=median", "--out", "x.nc"],
        ["median"],
    ),
    (
        "device",
        ["workspace", "paper-planar", *PLANAR_AXES, "--device", "tpu", "--out", "x.nc"],
        ["--device"],
    ),
    (
        "wfw without box",
        ["workspace", "paper-planar", *PLANAR_AXES, "--metrics", "wfw", "--out", "x.nc"],
        ["--wrench-box"],
    ),
    (
        "wrench box size",
        ["workspace", "paper-planar", *PLANAR_AXES, "--wrench-box", "1,2,3", "--out", "x.nc"],
        ["--wrench-box"],
    ),
    # trajectories
    (
        "waypoint size",
        ["trajectory", "paper-planar", "--waypoints", "0,0;1", "--out", "t.nc"],
        ["waypoint 2"],
    ),
    (
        "one waypoint",
        ["trajectory", "paper-planar", "--waypoints", "0,0", "--out", "t.nc"],
        ["2 waypoints"],
    ),
    (
        "tension method",
        ["trajectory", "paper-planar", *WAYPOINTS, "--method", "fastest"],
        ["--method"],
    ),
    (
        "closed form on a hybrid robot",
        ["trajectory", "hybrid.toml", "--waypoints", "0,0,0;0.1,0.1,0.1", "--out", "t.nc"]
        + ["--method", "closed_form"],
        ["closed_form", "joint actuators"],
    ),
    ("trajectory points", ["trajectory", "paper-planar", *WAYPOINTS, "--n", "1"], ["--n"]),
    (
        "trajectory output",
        ["trajectory", "paper-planar", "--waypoints", "0,0;1,1", "--out", "t.csv"],
        ["--out"],
    ),
    (
        "missing path file",
        ["trajectory", "paper-planar", "--path", "missing.csv", "--out", "t.nc"],
        ["missing.csv"],
    ),
    (
        "bad path file",
        ["trajectory", "paper-planar", "--path", "words.csv", "--out", "t.nc"],
        ["words.csv"],
    ),
    # tracking
    (
        "track controller",
        ["track", "paper-planar", *WAYPOINTS, "--controller", "pid"],
        ["--controller", "'pid'"],
    ),
    ("track mass error", ["track", "paper-planar", *WAYPOINTS, "--mass-error", "5 kg"], ["5 kg"]),
    (
        "track mass error too large",
        ["track", "paper-planar", *WAYPOINTS, "--mass-error", "150%"],
        ["--mass-error", "150%"],
    ),
    (
        "track anchor error",
        ["track", "paper-planar", *WAYPOINTS, "--anchor-error", "-0.002"],
        ["--anchor-error"],
    ),
    (
        "track centre-of-mass error",
        ["track", "paper-planar", *WAYPOINTS, "--com-error", "nan"],
        ["--com-error"],
    ),
    (
        "track length noise",
        ["track", "paper-planar", *WAYPOINTS, "--length-noise", "lots"],
        ["--length-noise"],
    ),
    ("track step", ["track", "paper-planar", *WAYPOINTS, "--dt", "0"], ["--dt"]),
    (
        "track output",
        ["track", "paper-planar", "--waypoints", "0,0;1,1", "--out", "t.csv"],
        ["--out", ".nc"],
    ),
    (
        "track waypoint size",
        ["track", "paper-planar", "--waypoints", "0,0;1", "--out", "t.nc"],
        ["waypoint 2"],
    ),
    # designs
    (
        "vary group",
        ["design", "paper-planar", "--out", "d.toml", "--vary", "base-attachment=0.2", *REGION],
        ["'base-attachment'"],
    ),
    (
        "vary syntax",
        ["design", "paper-planar", "--out", "d.toml", "--vary", "base-attachments", *REGION],
        ["--vary"],
    ),
    (
        "vary width",
        ["design", "paper-planar", "--out", "d.toml", "--vary", "masses=-1", *REGION],
        ["masses", "-1"],
    ),
    (
        "objective",
        [
            "design",
            "paper-planar",
            "--out",
            "d.toml",
            "--vary",
            "masses=0.1",
            "--objective",
            "worst",
            *REGION,
        ],
        ["'worst'"],
    ),
    (
        "design output",
        ["design", "paper-planar", "--out", "d.txt", "--vary", "masses=0.1", *REGION],
        ["--out"],
    ),
    (
        "region axis",
        [
            "design",
            "paper-planar",
            "--out",
            "d.toml",
            "--vary",
            "masses=0.1",
            "--region",
            "q3=0:1:0.5",
        ],
        ["q3"],
    ),
    (
        "force budget",
        [
            "design",
            "paper-planar",
            "--out",
            "d.toml",
            "--vary",
            "masses=0.1",
            "--force-budget",
            "10",
            *REGION,
        ],
        ["force-max"],
    ),
    (
        "design axes",
        [
            "design",
            "paper-planar",
            "--out",
            "d.toml",
            "--vary",
            "base-attachments=0.1",
            "--axes",
            "xw",
            *REGION,
        ],
        ["'xw'"],
    ),
    # the MCS check and the paper
    ("samples", ["validate-mcs", "paper-planar", "--samples", "0"], ["--samples"]),
    (
        "braking directions",
        ["validate-mcs", "paper-planar", "--braking", "--directions", "3"],
        ["--directions", "2 d = 4"],
    ),
    ("directions alone", ["validate-mcs", "paper-planar", "--directions", "8"], ["--braking"]),
    ("validation grid", ["validate-mcs", "planar.toml"], ["--axis"]),
    ("spatial step", ["paper", "--spatial-step", "0"], ["--spatial-step"]),
    ("paper folder", ["paper", "--out", "words.csv"], ["--out"]),
]

#: Runs every case through ``main()`` in one fresh interpreter: a JSON list of
#: ``[exit code, standard error, whether jax is imported]``.
SCRIPT = """
import contextlib, io, json, sys
from cablecap.cli import main
out = []
for args in json.loads(sys.argv[1]):
    sys.argv = ["cablecap", *args]
    err = io.StringIO()
    code = 0
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            main()
        except SystemExit as exc:
            code = exc.code
    out.append([code, err.getvalue(), "jax" in sys.modules])
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list]:
    folder = tmp_path_factory.mktemp("cli-fast")
    (folder / "folder.toml").mkdir()
    (folder / "words.csv").write_text("zero,one\n")
    save(robots.paper_planar(), folder / "planar.toml")
    save(hybrid(), folder / "hybrid.toml")
    args = json.dumps([a for _, a, _ in CASES])
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, args],
        capture_output=True,
        text=True,
        cwd=folder,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.splitlines()[-1])
    return {name: row for (name, _, _), row in zip(CASES, got, strict=True)}


@pytest.mark.parametrize(("name", "args", "culprits"), CASES, ids=[c[0] for c in CASES])
def test_input_error_is_one_line_before_jax(
    results: dict[str, list], name: str, args: list[str], culprits: list[str]
) -> None:
    code, stderr, jax_loaded = results[name]
    assert code == 2, (code, stderr)
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("cablecap: error: "), lines[0]
    for c in culprits:
        assert c in lines[0], (c, lines[0])
    assert not jax_loaded, f"{name}: jax was imported before the error was found"


def test_help_and_version_load_no_jax() -> None:
    code = (
        "import sys; from cablecap.cli import app\n"
        "for args in (['--version'], ['--help'], ['pose', '--help'], ['robots']):\n"
        "    app(args, standalone_mode=False)\n"
        "print('jax' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "False"


def plain_progress(args: list[str], cwd: Path) -> list[str]:
    """Standard error of a successful ``cablecap ARGS`` whose standard error is a pipe:
    its lines, after checking that no terminal control character is in them."""
    proc = subprocess.run(
        [sys.executable, "-m", "cablecap", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert not any(ch in proc.stderr for ch in "\x1b\r\b"), repr(proc.stderr)
    return proc.stderr.splitlines()


def test_trajectory_progress_is_plain_text_when_piped(tmp_path: Path) -> None:
    lines = plain_progress(
        [
            "trajectory",
            "paper-planar",
            "--waypoints",
            "0,120;20,150",
            "--deg",
            "--n",
            "21",
            "--out",
            "t.nc",
        ],
        tmp_path,
    )
    stages = [ln for ln in lines if ln.startswith("paper-planar: trajectory: ")]
    assert [s.split(": ")[-1] for s in stages] == [
        "time-optimal profile",
        "clearance along the path",
        "conservative profile",
        "writing",
    ], lines
    assert lines[-1].startswith("paper-planar: time-optimal "), lines


def test_workspace_progress_is_plain_text_when_piped(tmp_path: Path) -> None:
    lines = plain_progress(
        ["workspace", "paper-planar", *PLANAR_AXES, "--metrics", "seacm", "--out", "w.nc"],
        tmp_path,
    )
    # 12 x 12 poses: both axes are periodic, -180 and 180 deg the same pose.
    poses = [ln for ln in lines if ln.startswith("paper-planar: workspace: poses ")]
    assert poses[0].endswith(" 0/144") and poses[-1].endswith(" 144/144"), lines
    assert lines[-1].startswith("wrote w.nc (144 poses, "), lines
    assert (tmp_path / "w.nc").exists()


def test_quiet_writes_no_progress(tmp_path: Path) -> None:
    lines = plain_progress(
        [
            "workspace",
            "paper-planar",
            *PLANAR_AXES,
            "--metrics",
            "seacm",
            "--out",
            "w.nc",
            "--quiet",
        ],
        tmp_path,
    )
    assert lines == []


def test_choices_match_the_library() -> None:
    """The names the CLI checks before JAX loads are the library's, and so is its refusal
    of a closed form on a hybrid robot, word for word."""
    from cablecap import InputError, _choices
    from cablecap.store import DEVICES
    from cablecap.tension_distribution import METHODS, tensions

    assert _choices.TENSION_METHODS == METHODS
    assert _choices.DEVICES == DEVICES
    from cablecap.tracking import CONTROLLERS

    assert _choices.CONTROLLERS == CONTROLLERS
    robot = hybrid()
    zero = [0.0] * robot.dof
    for method in METHODS:
        try:
            tensions(robot, zero, zero, zero, method=method)
        except InputError as exc:
            library = str(exc)
        else:
            library = None
        try:
            _choices.check_actuated_method(robot, method)
        except InputError as exc:
            early = str(exc)
        else:
            early = None
        assert early == library, method
    assert _choices.ACTUATED_METHODS == ("min_norm", "min_sum")
