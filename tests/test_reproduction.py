"""The reproduction report (docs/reproduction.md) and the atlas and
reproduce commands."""

from __future__ import annotations

import difflib
import json
import re
from pathlib import Path

import numpy as np
import pytest

import gauche_pin as gp
from gauche_pin.analysis import reproduction as rp
from gauche_pin.analysis.plots import REPORT_FIGURES
from gauche_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def items() -> list[rp.Check]:
    return rp.checks()


def test_every_check_matches(items: list[rp.Check]) -> None:
    failed = [f"{c.section} {c.item}: report {c.report}, ours {c.ours}" for c in items
              if not c.ok]
    assert failed == []
    assert len(items) >= 130


def test_the_issues_numbers_are_all_there(items: list[rp.Check]) -> None:
    """Each item the reproduction must list (issue 6) has its rows."""
    sections = {c.section for c in items}
    for s in ("§2.4.3", "§2.4.4", "§4.2", "§4.3.1", "§4.3.2", "§4.4", "§5.4.1.1",
              "§5.4.1.2", "§5.4.2.1", "§5.4.2.2", "§5.4.2.3", "§5.4.2.4", "§5.4.3.1",
              "§5.4.3.2"):
        assert s in sections
    by_item = {c.item: c for c in items}
    lead = by_item["fichter: lead of the screw, 2π·|pitch|"]
    assert lead.report == 12.67 and lead.ours == pytest.approx(12.679, abs=1e-3)
    # The handedness: the null twist is the printed eigenvector, sign included.
    assert by_item["fichter: null twist = the printed eigenvector"].ok
    assert by_item["ssm_regular: number of null twists"].ours == 3.0
    assert sum(c.item.startswith("eigenvalue") for c in items) == 12
    assert by_item["K[x,ry]"].ours == pytest.approx(1472.09, rel=1e-5)
    for key, kind in (("tssm_3c", "3c"), ("tssm_4d", "4d"), ("tssm_4b", "4b"),
                      ("tssm_5a_1", "5a"), ("tssm_5a_2", "5a"), ("mssm_5b_hunt", "5b"),
                      ("mssm_5a_1", "5a"), ("mssm_5a_2", "5a"), ("mssm_5a_3", "5a")):
        (row,) = [c for c in items if c.item.startswith(f"{key}: type (")]
        assert row.ours_text == kind and row.report_text == kind
        assert by_item[f"{key}: rank of the leg lines"].ours < 6
    assert by_item["v_y max at (x, y) [cm]"].ours_text == "(-0.421, -1.263)"
    # What is more degenerate than the report says is shown, not counted.
    info = {c.item: c.ours_text for c in items if c.kind == "info"}
    assert info == {"tssm_4b: type of the smallest dependent family": "3a",
                    "mssm_5b_hunt: type of the smallest dependent family": "3d"}
    # Printed numbers are held to their precision, the loads to 2 %.
    numbers = [c for c in items if c.kind == "number" and c.report]
    assert max(c.rtol for c in numbers if c.section == "§2.4.4") <= 0.02
    assert max(c.rtol for c in numbers if c.section.startswith("§4.")) <= 0.04


def test_a_check_fails_when_ours_is_off() -> None:
    c = rp.Check("§4.2", "K[x,x]", 51.0841, 52.0, "N/cm", 1e-3)
    assert not c.ok and c.rel_diff == pytest.approx(0.0179, rel=1e-2)
    assert "**no**" in rp.render([c])
    assert rp.Check("§x", "a statement", None, 0.0, "", 0.0, passed=False).ok is False
    assert rp.summary([c])["failed"] == ["§4.2 K[x,x]"]
    with pytest.raises(gp.ConfigurationError, match="unknown check kind"):
        rp.Check("§x", "y", 1.0, 1.0, "", 0.0, kind="maybe")
    zero = rp.Check("§x", "pitch", 0.0, 1e-12, "cm/rad", 1e-9)
    assert zero.absolute and zero.ok
    # Below the noise floor: the value prints as 0, its difference as < 1e-10.
    assert "| pitch | 0 | 0 | cm/rad | abs. < 1e-10 | abs. 1e-09 |" in rp.render([zero])
    small = rp.Check("§x", "pitch", 0.0, 2e-10, "cm/rad", 1e-9)
    assert "| pitch | 0 | 2e-10 | cm/rad | abs. 2.00e-10 | abs. 1e-09 |" in rp.render([small])
    assert rp.NOISE_FLOOR == 1e-10 and "below 1e-10" in rp.render([small])


# -- the committed document, compared structurally and byte for byte ---------------------

# A decimal number (with a point or an exponent) inside a text cell; section
# numbers such as 5.4.2.1 are not numbers.
_DECIMAL = re.compile(r"(?<![\d.])[-+]?\d+\.\d+(?:e[-+]?\d+)?(?![.\d])|(?<![\d.])[-+]?\d+e[-+]?\d+")
_NUMBER_CELL = re.compile(r"^(abs\. )?([-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?)$")
_TWIST = re.compile(
    r"a rotation about the axis \(([^)]*)\) through \(([^)]*)\) cm"
    r"|a screw of pitch (\S+) cm/rad about \(([^)]*)\) through \(([^)]*)\) cm"
    r"|a translation along \(([^)]*)\)")


def _tables(text: str) -> tuple[list[str], dict[tuple[str, str], list[str]]]:
    """(header, {(section, item): cells}) of the document's tables."""
    section, header = "", []
    rows: dict[tuple[str, str], list[str]] = {}
    for line in text.splitlines():
        if line.startswith("## "):
            section = line[3:]
        elif line.startswith("| ") and not line.startswith("|---"):
            cells = [c.strip().replace("\\|", "|")
                     for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            if cells[0] == "item":
                header = cells
                continue
            key = (section, cells[0])
            assert key not in rows, f"duplicate row {key}"
            rows[key] = cells
    return header, rows


def _unit(number: str) -> float:
    """One unit of the last printed digit of a number."""
    mantissa, _, exponent = number.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (int(exponent or 0) - decimals)


def _same_number(a: str, b: str) -> bool:
    """Equal to the printed precision: within one unit of the coarser last
    digit (a value on a rounding boundary may print either way)."""
    return abs(float(a) - float(b)) <= max(_unit(a), _unit(b)) * (1 + 1e-9)


def _twist_rows(text: str) -> np.ndarray:
    """The twists (v [m/s], ω [rad/s]) about the base origin of the null-twist
    descriptions in ``text`` (a screw through X of pitch h: ω = a,
    v = X × a + h·a)."""
    rows = []
    for m in _TWIST.finditer(text):
        if m.group(6) is not None:
            rows.append([*map(float, m.group(6).split(",")), 0.0, 0.0, 0.0])
            continue
        h = 0.0 if m.group(1) is not None else float(m.group(3)) * 1e-2
        a = np.array([float(x) for x in (m.group(1) or m.group(4)).split(",")])
        X = np.array([float(x) for x in (m.group(2) or m.group(5)).split(",")]) * 1e-2
        rows.append([*(np.cross(X, a) + h * a), *a])
    return np.array(rows).reshape(-1, 6)


def _same_span(a: np.ndarray, b: np.ndarray, tol: float = 1e-2) -> bool:
    """Whether the rows of a and b span the same subspace (the projectors
    within ``tol``: the descriptions print three digits)."""
    if a.shape != b.shape:
        return False
    if len(a) == 0:
        return True

    def projector(m: np.ndarray) -> np.ndarray:
        _, s, vt = np.linalg.svd(m)
        basis = vt[: int(np.count_nonzero(s > 1e-6 * s[0]))]
        return basis.T @ basis

    return bool(np.abs(projector(a) - projector(b)).max() <= tol)


def _same_text(a: str, b: str) -> bool:
    """Text equal; null-twist descriptions the same subspace; decimal numbers
    equal to their printed precision."""
    if not _same_span(_twist_rows(a), _twist_rows(b)):
        return False
    a, b = _TWIST.sub("<twist>", a), _TWIST.sub("<twist>", b)
    na, nb = _DECIMAL.findall(a), _DECIMAL.findall(b)
    return (_DECIMAL.sub("<n>", a) == _DECIMAL.sub("<n>", b) and len(na) == len(nb)
            and all(_same_number(x, y) for x, y in zip(na, nb, strict=True)))


def _same_cell(a: str, b: str) -> bool:
    ma, mb = _NUMBER_CELL.match(a), _NUMBER_CELL.match(b)
    if ma and mb:
        return ma.group(1) == mb.group(1) and _same_number(ma.group(2), mb.group(2))
    return _same_text(a, b)


def structural_differences(committed: str, rendered: str) -> list[str]:
    """What differs between two reproduction documents beyond the last
    printed digit and the choice of basis of a null space: the text outside
    the tables, rows missing on either side, and cells that differ."""
    out = []
    prose = [[x for x in t.splitlines() if not x.startswith("|")]
             for t in (committed, rendered)]
    for line in difflib.unified_diff(*prose, n=0, lineterm=""):
        if line[:1] in "+-" and line[:3] not in ("+++", "---"):
            where = "rendered" if line[0] == "+" else "committed"
            out.append(f"text only in the {where} document: {line[1:]!r}")
    (head_a, rows_a), (head_b, rows_b) = _tables(committed), _tables(rendered)
    if head_a != head_b:
        out.append(f"table header: committed {head_a}, rendered {head_b}")
    for key in rows_a.keys() - rows_b.keys():
        out.append(f"{key[0]} | {key[1]}: only in the committed document")
    for key in rows_b.keys() - rows_a.keys():
        out.append(f"{key[0]} | {key[1]}: only in the rendered document")
    if list(rows_a.keys() & rows_b.keys()) and [k for k in rows_a if k in rows_b] != [
            k for k in rows_b if k in rows_a]:
        out.append("the rows are in another order")
    for key in rows_a.keys() & rows_b.keys():
        for column, a, b in zip(head_a, rows_a[key], rows_b[key], strict=True):
            if not _same_cell(a, b):
                out.append(f"{key[0]} | {key[1]} | {column}: committed {a!r}, rendered {b!r}")
    return sorted(out)


def _figures() -> list[tuple[str, str, str]]:
    return [(f.number, f.caption, f"figures/{f.filename}") for f in REPORT_FIGURES]


def test_committed_report_is_up_to_date(items: list[rp.Check]) -> None:
    """docs/reproduction.md is what the code generates (run
    ``gauche-pin reproduce`` after changing the analysis): first the same
    rows, numbers and null spaces, then byte for byte (canonical bases and
    the noise floor make the text independent of the machine)."""
    figures = _figures()
    committed = (ROOT / "docs" / "reproduction.md").read_text(encoding="utf-8")
    rendered = rp.render(items, figures)
    assert structural_differences(committed, rendered) == []
    if committed != rendered:  # same numbers and spaces: a printing difference
        first = next(i for i, (a, b) in enumerate(
            zip(committed.splitlines(), rendered.splitlines(), strict=False)) if a != b)
        pytest.fail(f"structurally equal but not byte-identical from line {first + 1}:\n"
                    f"committed: {committed.splitlines()[first]}\n"
                    f"rendered:  {rendered.splitlines()[first]}")
    assert committed == rendered
    for _number, _caption, path in figures:
        assert (ROOT / "docs" / path).is_file(), path
    n = rp.summary(items)["total"]
    assert f"{n} of {n} match" in (ROOT / "README.md").read_text(encoding="utf-8")


def test_structural_comparison_sees_numbers_and_subspaces(items: list[rp.Check]) -> None:
    """The comparison accepts another basis of the same null space and a
    flip of the last digit, and reports anything else."""
    text = rp.render(items, _figures())
    assert structural_differences(text, text) == []
    ssm = ("a rotation about the axis (1, 0, 0) through (0, 0, 77.3) cm; a rotation about "
           "the axis (0, 1, 0) through (0, 0, 77.3) cm")
    assert ssm in text
    # The basis LAPACK gave before (committed once), the same span: accepted.
    other = ("a rotation about the axis (0.928, -0.373, 0) through (0, 0, 77.3) cm; a "
             "rotation about the axis (0.373, 0.928, 0) through (0, 0, 77.3) cm")
    assert structural_differences(text, text.replace(ssm, other)) == []
    # Any three axes through the common point span the same rotations; an
    # axis through another point does not.
    tilted = other.replace("(0.373, 0.928, 0)", "(0.373, 0.8, 0.47)")
    assert structural_differences(text, text.replace(ssm, tilted)) == []
    moved = other.replace("through (0, 0, 77.3)", "through (0, 0, 70)", 1)
    (diff,) = structural_differences(text, text.replace(ssm, moved))
    assert "ssm_regular: number of null twists | note" in diff
    # A number off by more than its last digit, a word changed.
    row = "| K[x,x] | 51.0841 | 51.0897 |"
    assert row in text
    assert structural_differences(text, text.replace(row, "| K[x,x] | 51.0841 | 51.0898 |")
                                  ) == []
    (diff,) = structural_differences(text, text.replace(row, "| K[x,x] | 51.0841 | 51.0899 |"))
    assert "K[x,x] | ours: committed '51.0897', rendered '51.0899'" in diff
    assert len(structural_differences(text, text.replace("printed J⁻¹", "printed J"))) == 5
    assert structural_differences(text, text.replace("legs 1, 2, 4, 6", "legs 1, 2, 4, 5"))
    assert structural_differences(text, text.replace("| K[x,x] |", "| K[x,X] |"))
    assert structural_differences(text, text.replace("Noise floor", "Noise"))


def test_reproduce_command_writes_the_report_and_figures(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["matched"] == out["total"] and out["failed"] == []
    text = (tmp_path / "reproduction.md").read_text(encoding="utf-8")
    links = re.findall(r"!\[Fig\. [0-9.]+\]\(([^)]+)\)", text)
    assert len(links) == len(REPORT_FIGURES)
    for link in links:
        data = (tmp_path / link).read_bytes()
        assert data[:4] == b"\x89PNG" and len(data) > 10_000


def test_atlas_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["atlas", "v_x", "--range=-8cm:8cm,-8cm:8cm", "--n", "20", "--kind", "both",
                 "--out", str(tmp_path)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["min"]["report_value"] == pytest.approx(6.7303, rel=1e-4)
    assert out["max"]["report_coordinates"] == pytest.approx([-0.421, -8.0], abs=1e-3)
    assert len(out["files"]) == 3
    saved = np.load(tmp_path / "v_x_x_y.npz")
    assert saved["values"].shape == (20, 20)
    assert saved["x"] == pytest.approx(np.linspace(-0.08, 0.08, 20))
    # Report units for bare numbers, an angle axis, a base pose.
    code = main(["atlas", "manipulability", "--axes", "psi,theta", "--report-units",
                 "--range=-90:90,-30:30", "--n", "9", "--base", "1,0,50.99,0,0,0",
                 "--out", str(tmp_path), "--overwrite"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    psi, theta = out["min"]["report_coordinates"]
    assert abs(psi) == pytest.approx(90.0)  # Fichter's singularity
    pose = gp.report_pose(1, 0, 50.99, psi, theta, 0)
    assert out["min"]["value"] == pytest.approx(gp.analysis.manipulability(gp.main_gauche(),
                                                                            pose))


@pytest.mark.parametrize("argv,message", [
    (["atlas", "K_xy"], "unknown quantity 'K_xy'"),
    (["atlas", "K_xx", "--n", "0"], "at least 1 point"),
    (["atlas", "K_xx", "--range=nan:1,0:1"], "must be finite"),
    (["atlas", "K_xx", "--range=0:1"], "START:STOP,START:STOP"),
    (["atlas", "K_xx", "--range=0:1cn,0:1"], "not a number"),
    (["atlas", "K_xx", "--axes", "x,q"], "unknown coordinate 'q'"),
])
def test_atlas_command_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                 argv: list[str], message: str) -> None:
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = json.loads(capsys.readouterr().err)
    assert message in err["message"]


@pytest.mark.parametrize("argv,message", [
    (["--range=-8deg:8deg,-8cm:8cm"], "x is a length: '-8deg' has the unit 'deg'"),
    (["--range=-8cm:8cm,-0.1rad:0.1rad"], "y is a length: '-0.1rad' has the unit 'rad'"),
    (["--axes", "psi,theta", "--range=-8cm:8cm,-30deg:30deg"],
     "psi is an angle: '-8cm' has the unit 'cm'"),
    (["--axes", "x,theta", "--range=-8cm:8cm,-30deg:30mm"],
     "theta is an angle: '30mm' has the unit 'mm'"),
    (["--axes", "z,phi", "--range=40cm:0.6m,-1m:1m"], "phi is an angle: '-1m' has the unit 'm'"),
    (["--base", "0,0,51deg,0,0,0"], "z is a length: '51deg' has the unit 'deg'"),
    (["--base", "0,0,0.51,0,0,2cm"], "phi is an angle: '2cm' has the unit 'cm'"),
    (["--base", "0,0,0.51,0,0"], "expected six coordinates x,y,z,psi,theta,phi, got 5"),
])
def test_atlas_units_are_checked_against_the_axis(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  argv: list[str], message: str) -> None:
    assert main(["atlas", "K_xx", "--n", "3", *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in json.loads(err)["message"]
    assert not (tmp_path / "out").exists()  # refused before the work
    # The right units are read as such.
    assert main(["atlas", "K_xx", "--n", "3", "--axes", "x,theta",
                 "--range=-80mm:0.08m,-30deg:0.5236rad", "--base", "0,0,510mm,0,0,0deg",
                 "--out", str(tmp_path / "ok")]) == 0
    out = json.loads(capsys.readouterr().out)
    saved = np.load(tmp_path / "ok" / "K_xx_x_theta.npz")
    np.testing.assert_allclose(saved["x"], [-0.08, 0.0, 0.08], atol=1e-15)
    np.testing.assert_allclose(saved["theta"], [-np.pi / 6, (0.5236 - np.pi / 6) / 2, 0.5236],
                               atol=1e-15)
    np.testing.assert_allclose(saved["base"], [0, 0, 0.51, 0, 0, 0], atol=1e-15)
    assert out["n"] == [3, 3]


def _refuse_the_work(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("the work started before the output was checked")

    monkeypatch.setattr(gp.analysis, "atlas", boom)
    monkeypatch.setattr(rp, "checks", boom)


def _bad_outputs(tmp_path: Path) -> list[tuple[str, str]]:
    (tmp_path / "afile").write_text("x", encoding="utf-8")
    return [("/proc/x", "cannot be created"), (str(tmp_path / "afile"), "is a file"),
            (str(tmp_path / "afile" / "sub"), "is under the file"), ("", "is empty")]


@pytest.mark.parametrize("command", [["atlas", "F_z"], ["reproduce"]])
def test_unusable_output_folders_fail_before_the_work(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        command: list[str]) -> None:
    _refuse_the_work(monkeypatch)
    for out, message in _bad_outputs(tmp_path):
        assert main([*command, "--out", out]) == 2, out
        err = capsys.readouterr().err
        assert err.count("\n") == 1
        error = json.loads(err)
        assert error["error"] == "OutputPathError" and message in error["message"], out


def test_atlas_needs_overwrite_for_a_folder_with_files(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "atlases"
    out.mkdir()
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["atlas", "K_zz", "--n", "4", "--out", str(out)]) == 2
    message = json.loads(capsys.readouterr().err)["message"]
    assert message.startswith(f"{out}: the atlas folder already holds 1 entry (notes.txt)")
    assert "--overwrite" in message and "\n" not in message
    assert sorted(e.name for e in out.iterdir()) == ["notes.txt"]
    assert main(["atlas", "K_zz", "--n", "4", "--out", str(out), "--overwrite"]) == 0
    capsys.readouterr()
    assert sorted(e.name for e in out.iterdir()) == ["K_zz_x_y.npz", "K_zz_x_y_surface.png",
                                                      "notes.txt"]
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine"
    # A second atlas into the same folder does not replace the first silently.
    assert main(["atlas", "K_zz", "--n", "5", "--out", str(out)]) == 2
    assert "already holds 3 entries" in json.loads(capsys.readouterr().err)["message"]
    assert np.load(out / "K_zz_x_y.npz")["values"].shape == (4, 4)


@pytest.mark.parametrize("n", ["5000", "200"])
def test_an_atlas_too_large_for_the_memory_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        n: str) -> None:
    _refuse_the_work(monkeypatch)
    import importlib

    module = importlib.import_module("gauche_pin.analysis.atlas")
    limit = 12e9 if n == "5000" else 20e6
    monkeypatch.setattr(module, "memory_limit", lambda: (limit, "half the available memory"))
    assert main(["atlas", "F_z", "--n", n, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    error = json.loads(err)
    assert error["error"] == "MemoryLimitError"
    expected = {"5000": "5000 × 5000 poses and their surface figure needs about 13.4 GB of "
                        "memory, above the limit of 12 GB",
                "200": "200 × 200 poses and their surface figure needs about 29.9 MB of "
                       "memory, above the limit of 20 MB"}[n]
    assert expected in error["message"] and "(half the available memory); lower --n" in err
    assert not (tmp_path / "out").exists()


def test_reproduce_replaces_its_own_output_only(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        items: list[rp.Check]) -> None:
    """docs/ holds other documents: reproduce writes beside them, replaces its
    own report and figures, and asks --overwrite for anything else in their
    way."""
    docs = tmp_path / "docs"
    (docs / "figures").mkdir(parents=True)
    (docs / "protocol.md").write_text("# the wire protocol", encoding="utf-8")
    (docs / "reproduction.md").write_text(
        (ROOT / "docs" / "reproduction.md").read_text(encoding="utf-8"), encoding="utf-8")
    figure = REPORT_FIGURES[0].filename
    (docs / "figures" / figure).write_bytes(b"old")
    monkeypatch.setattr(rp, "checks", lambda: items)
    assert main(["reproduce", "--no-figures", "--out", str(docs)]) == 0
    capsys.readouterr()
    assert (docs / "protocol.md").read_text(encoding="utf-8") == "# the wire protocol"
    assert (docs / "reproduction.md").read_text(encoding="utf-8") == rp.render(items, ())
    # Someone else's reproduction.md, or a foreign file among the figures.
    (docs / "reproduction.md").write_text("# my notes", encoding="utf-8")
    assert main(["reproduce", "--no-figures", "--out", str(docs)]) == 2
    assert json.loads(capsys.readouterr().err)["message"] == (
        f"{docs / 'reproduction.md'}: was not written by gauche-pin reproduce; pass "
        "--overwrite to replace it, or choose another folder")
    assert (docs / "reproduction.md").read_text(encoding="utf-8") == "# my notes"
    assert main(["reproduce", "--no-figures", "--out", str(docs), "--overwrite"]) == 0
    capsys.readouterr()
    assert (docs / "reproduction.md").read_text(encoding="utf-8") == rp.render(items, ())
    (docs / "figures" / "mine.png").write_bytes(b"mine")
    _refuse_the_work(monkeypatch)
    assert main(["reproduce", "--out", str(docs)]) == 2
    assert "holds 1 entries that gauche-pin reproduce does not write (mine.png)" in \
        json.loads(capsys.readouterr().err)["message"]
    assert (docs / "figures" / figure).read_bytes() == b"old"
