"""The gauche-pin command line: info, ik and fk with JSON in and out."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gauche_pin as gp
from gauche_pin.cli import main


def _run(argv: list[str], capsys: pytest.CaptureFixture[str], stdin: str | None = None,
         monkeypatch: pytest.MonkeyPatch | None = None) -> tuple[int, str, str]:
    if stdin is not None and monkeypatch is not None:
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_info_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(["info", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    g = gp.main_gauche()
    np.testing.assert_allclose(data["nominal_leg_lengths"], g.nominal_leg_lengths)
    assert data["stroke"] == list(g.stroke)
    assert data["damper_stiffness"] == 8e4


def test_info_table_in_report_units(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(["info", "--report-units"], capsys)
    assert code == 0
    assert "9.7583" in out and "47.9329" in out and "[35, 60] cm" in out


def test_ik_then_fk_round_trip(capsys: pytest.CaptureFixture[str]) -> None:
    pose = {"position": [4, -5, 47], "euler": [15, -10, 20]}
    code, out, _ = _run(["ik", "--geometry", "main_gauche_printed", "--report-units",
                         json.dumps(pose)], capsys)
    assert code == 0
    rho = json.loads(out)["leg_lengths"]
    expected = gp.inverse_kinematics(gp.main_gauche(as_printed=True),
                                     gp.report_pose(4, -5, 47, 15, -10, 20)) * 100
    np.testing.assert_allclose(rho, expected, rtol=1e-14)
    request = {"rho": rho, "guess": {"coordinates": [0, 0, 45, 0, 0, 0]}}
    code, out, _ = _run(["fk", "--geometry", "main_gauche_printed", "--report-units",
                         json.dumps(request)], capsys)
    assert code == 0
    res = json.loads(out)
    assert res["converged"] and res["method"] == "kinematic_matrix"
    np.testing.assert_allclose(res["position"], [4, -5, 47], atol=1e-9)
    np.testing.assert_allclose(res["leg_lengths"], rho, atol=1e-9)


def test_ik_list_from_stdin(capsys: pytest.CaptureFixture[str],
                            monkeypatch: pytest.MonkeyPatch) -> None:
    poses = [{"coordinates": [0, 0, 0.5099, 0, 0, 0]}, {"position": [0.01, 0, 0.5]}]
    code, out, _ = _run(["ik"], capsys, json.dumps(poses), monkeypatch)
    assert code == 0
    data = json.loads(out)
    assert len(data) == 2
    np.testing.assert_allclose(data[0]["leg_lengths"], gp.main_gauche().nominal_leg_lengths)


@pytest.mark.parametrize(
    ("argv", "error"),
    [
        (["fk", '{"rho": [0.7, 0.48, 0.48, 0.48, 0.48, 0.48]}'], "StrokeLimitFKError"),
        (["fk", '{"rho": [0.48, 0.48]}'], "ConfigurationError"),
        (["fk", '{"rho": [0.48, 0.48, [1]]}'], "ConfigurationError"),
        (["fk", '{"rho": [0.48, 0.48, 0.48, 0.48, 0.48, 0.48], "tol": "abc"}'],
         "ConfigurationError"),
        (["fk", '{"rho": [0.48, 0.48, 0.48, 0.48, 0.48, 0.48], "method": [1]}'],
         "ConfigurationError"),
        (["fk", '{"rho": [0.48, 0.48, 0.48, 0.48, 0.48, 0.48], "jacobian": [1]}'],
         "ConfigurationError"),
        (["fk", '{"rho": [0.48, 0.48, 0.48, 0.48, 0.48, 0.48], "speed": 1}'],
         "ConfigurationError"),
        (["ik", '{"position": [0, 0, 0.5], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}'],
         "NotARotationError"),
        (["ik", '{"position": [0, 0, "x"]}'], "ConfigurationError"),
        (["ik", "{not json"], "ConfigurationError"),
    ],
)
def test_errors_exit_2_with_json_on_stderr(capsys: pytest.CaptureFixture[str], argv: list[str],
                                           error: str) -> None:
    code, out, err = _run(argv, capsys)
    assert code == 2 and out == ""
    assert json.loads(err)["error"] == error


def test_console_script_is_installed() -> None:
    script = Path(sys.executable).with_name("gauche-pin")
    exe = [str(script)] if script.exists() else [shutil.which("gauche-pin") or "gauche-pin"]
    proc = subprocess.run([*exe, "info"], capture_output=True, text=True, check=True)
    assert "main gauche" in proc.stdout


def test_ik_flags_a_pose_below_the_base(capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's pose: every leg within its stroke, but pointing down."""
    code, out, _ = _run(["ik", '{"position": [0, 0, -0.5], "euler": [0, 0, 0]}'], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["out_of_stroke"] == []
    assert data["assembly"] == "below the base: legs 1, 2, 3, 4, 5, 6 point down (B_i below A_i)"
    assert data["reachable"] is False
    np.testing.assert_allclose(data["leg_lengths"], 0.5402456929953259, rtol=1e-15)
    code, out, _ = _run(["ik", '[{"coordinates": [0, 0, 0.5099, 0, 0, 0]}, '
                               '{"coordinates": [0, 0, 0.5099, 0, 3.1416, 0]}]'], capsys)
    nominal, flipped = json.loads(out)
    assert (nominal["assembly"], nominal["reachable"]) == ("working", True)
    assert flipped["assembly"] == "upside down: the platform's z axis points down"
    assert flipped["reachable"] is False


def test_fk_from_a_guess_below_the_base(capsys: pytest.CaptureFixture[str]) -> None:
    g = gp.main_gauche()
    rho = g.nominal_leg_lengths.tolist()
    below = {"coordinates": [0, 0, 0.0714 - 0.5099, 0, 0, 0]}  # the nominal pose's mirror
    code, out, err = _run(["fk", json.dumps({"rho": rho, "guess": below})], capsys)
    assert code == 2 and out == ""
    error = json.loads(err)
    assert error["error"] == "AssemblyModeError"
    assert "the guess is outside the working assembly mode: below the base" in error["message"]
    code, out, _ = _run(["fk", json.dumps({"rho": rho, "guess": below, "assembly": "any"})],
                        capsys)
    assert code == 0
    data = json.loads(out)
    assert data["assembly"] == "below_base"
    np.testing.assert_allclose(data["position"], [0, 0, 0.0714 - 0.5099], atol=1e-12)
    code, out, _ = _run(["fk", json.dumps({"rho": rho})], capsys)
    assert json.loads(out)["assembly"] == "working"


def test_ik_of_an_empty_list_prints_an_empty_list(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(["ik", "[]"], capsys)
    assert (code, out, err) == (0, "[]\n", "")


def test_ik_help_says_a_missing_orientation_is_level(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["ik", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert 'Without "euler" or "rotation" the platform is level (the identity rotation)' in text
    # ... which is what it computes.
    code, out, _ = _run(["ik", '{"position": [0.01, 0, 0.5]}'], capsys)
    assert code == 0
    expected = gp.inverse_kinematics(gp.main_gauche(), gp.pose_from_coordinates(
        [0.01, 0, 0.5, 0, 0, 0]))
    np.testing.assert_allclose(json.loads(out)["leg_lengths"], expected, rtol=1e-15)


def test_errors_are_written_in_utf8_not_escaped() -> None:
    """Even where the locale asks for ASCII."""
    bad = '{"position": [0, 0, 0.5], "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}'
    env = {"PATH": "/usr/bin:/bin", "PYTHONIOENCODING": "ascii", "LC_ALL": "C",
           "PYTHONPATH": str(Path(gp.__file__).parents[1])}  # the package under test
    proc = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "ik", bad],
                          capture_output=True, env=env, check=False)
    assert proc.returncode == 2 and proc.stdout == b""
    line = proc.stderr.decode("utf-8")
    assert line.count("\n") == 1 and "\\u" not in line
    assert json.loads(line)["message"] == ("rotation matrix is not in SO(3): max|RᵀR − I| = 3 "
                                           "(limit 1e-08), det R = 2 (must be +1)")


def test_a_reader_that_closes_early_ends_the_command_without_a_traceback(tmp_path):
    """``gauche-pin run ... | head -1``: the reader is gone before the
    summary is printed; the run's files are written and no traceback shows."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood", "--quiet",
         "--distance", "0.002", "--out", str(tmp_path / "wood")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader leaves at once
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=300)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert code == 141
    assert (tmp_path / "wood" / "stats.json").is_file()
