"""Where runs write, and that nothing is lost (issue 10, items 1 and 2).

A run gets a fresh numbered folder ``runs/<name>/NNN`` with a ``latest``
link; ``--out`` must be new or empty unless ``--overwrite``, and then only
the earlier run's files (its manifest's) are replaced; a bad output is a
one-line error with exit status 2 before anything is simulated.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gauche_pin._outputs import (
    MANIFEST,
    clear_earlier_run,
    discard_run_folder,
    new_run_folder,
    output_folder,
    record_run,
    run_folder,
)
from gauche_pin.cli import main
from gauche_pin.errors import OutputPathError
from gauche_pin.tasks import load_task

ROOT = Path(__file__).resolve().parents[1]
WOOD = str(ROOT / "controllers" / "contour_wood.toml")
QUICK = ["--max-time", "3", "--preset", "ideal", "--quiet"]  # 3 s of robot time, ~0.5 s


def digest(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and a hash of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# -- the folders ------------------------------------------------------------------------


def test_run_folders_are_numbered_and_latest_links_the_newest(tmp_path: Path) -> None:
    first = new_run_folder(tmp_path / "runs", "wood")
    second = run_folder(None, "wood", root=tmp_path / "runs")
    assert (first.name, second.name) == ("001", "002") and first.parent == second.parent
    latest = first.parent / "latest"
    assert latest.is_symlink() and os.readlink(latest) == "002"
    assert latest.resolve() == second.resolve()
    # A run that wrote nothing leaves no folder; latest goes back to the newest left.
    (first / "log.csv").write_text("t\n")
    assert discard_run_folder(second) and not second.exists()
    assert os.readlink(latest) == "001"
    assert not discard_run_folder(first) and (first / "log.csv").is_file()  # never a non-empty one
    assert new_run_folder(tmp_path / "runs", "wood").name == "002"
    for name in ("", "..", "a/b"):
        with pytest.raises(OutputPathError, match="one folder name"):
            new_run_folder(tmp_path / "runs", name)


def test_output_folder_refuses_what_cannot_take_a_run(tmp_path: Path) -> None:
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    cases = {"": "is empty", str(afile): "is a file", str(afile / "sub"): "under the file"}
    if Path("/proc").is_dir() and os.name == "posix":
        cases["/proc/x"] = "cannot be created"
    for path, reason in cases.items():
        with pytest.raises(OutputPathError, match=reason) as info:
            output_folder(path)
        assert "\n" not in str(info.value) and isinstance(info.value, OSError)
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "notes.txt").write_text("mine\n")
    with pytest.raises(OutputPathError, match=r"holds 1 entry .*--overwrite"):
        output_folder(tmp_path / "used")
    assert output_folder(tmp_path / "used", overwrite=True) == tmp_path / "used"
    assert afile.read_text() == "mine\n"


def test_overwriting_replaces_the_earlier_runs_files_and_keeps_the_rest(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    (folder / "figs").mkdir(parents=True)
    for name in ("log.csv", "fig_old.png", "notes.txt", "figs/a.png"):
        (folder / name).write_text(name)
    (tmp_path / "outside.txt").write_text("mine")
    (folder / MANIFEST).write_text(json.dumps(
        {"files": ["log.csv", "fig_old.png", "figs/a.png", "figs", "../outside.txt", "/etc/x"]}))
    manifest = record_run(folder, [folder / "log.csv", folder / "stats.json"])
    assert json.loads(manifest.read_text()) == {"files": ["log.csv", "stats.json"]}
    left = sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))
    assert left == ["figs", "log.csv", MANIFEST, "notes.txt"]  # the folder itself stays
    assert (tmp_path / "outside.txt").read_text() == "mine"  # never outside the folder
    assert clear_earlier_run(folder) == [folder / "log.csv"]  # stats.json was never written
    assert sorted(p.name for p in folder.iterdir()) == ["figs", "notes.txt"]
    (folder / MANIFEST).write_text("not json")
    with pytest.raises(OutputPathError, match="not a run's manifest"):
        clear_earlier_run(folder)


# -- gauche-pin run -----------------------------------------------------------------------


def test_a_second_run_keeps_the_first_runs_files(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 10 item 1: a second `gauche-pin run` replaced the first one's
    log and figures in runs/wood/; each run now gets its own folder."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", WOOD, *QUICK]) == 0
    first = digest(tmp_path / "runs" / "wood" / "001")
    assert {"log.csv", "run.json", "stats.json", MANIFEST} <= set(first)
    assert main(["run", WOOD, *QUICK, "--seed", "1"]) == 0
    assert digest(tmp_path / "runs" / "wood" / "001") == first  # untouched
    second = tmp_path / "runs" / "wood" / "002"
    assert json.loads((second / "run.json").read_text())["robot"]["seed"] == 1
    assert (tmp_path / "runs" / "wood" / "latest").resolve() == second.resolve()
    written = json.loads((second / MANIFEST).read_text())["files"]
    assert sorted(written) == sorted(p.name for p in second.iterdir() if p.name != MANIFEST)


def test_a_run_that_fails_before_writing_leaves_no_folder(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """The run folder is made before the run (to check it): a run that then
    fails (no robot at that address) removes it, and the folders made for
    it, and latest still links the newest run."""
    monkeypatch.chdir(tmp_path)
    nowhere = ["--robot", "tcp://127.0.0.1:1", "--token", "abc"]  # connection refused
    assert main(["run", WOOD, *nowhere]) == 2
    assert main(["run", WOOD, "--out", "a/b/c", *nowhere]) == 2
    assert list(tmp_path.iterdir()) == []
    assert main(["run", WOOD, *QUICK]) == 0
    assert main(["run", WOOD, *nowhere]) == 2
    base = tmp_path / "runs" / "wood"
    assert sorted(p.name for p in base.iterdir()) == ["001", "latest"]
    assert os.readlink(base / "latest") == "001"


def test_a_non_empty_out_is_refused_before_simulating(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """Without --overwrite: exit status 2 at once (20 s of robot time would
    take seconds), one line, and the folder as it was."""
    load_task(WOOD)  # the imports, outside the timing
    out = tmp_path / "done"
    out.mkdir()
    (out / "log.csv").write_text("an earlier run\n")
    before = digest(out)
    start = time.perf_counter()
    assert main(["run", WOOD, "--out", str(out), "--max-time", "20", "--quiet"]) == 2
    assert time.perf_counter() - start < 0.5
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "OutputPathError" in err and "--overwrite" in err
    assert digest(out) == before


def test_overwrite_writes_into_a_used_folder_and_never_mixes_two_runs(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    (out / "fig_2_99_old.png").write_text("an earlier run's figure")
    (out / MANIFEST).write_text(json.dumps({"files": ["fig_2_99_old.png", "log.csv"]}))
    assert main(["run", WOOD, "--out", str(out), "--overwrite", *QUICK]) == 0
    names = {p.name for p in out.iterdir()}
    assert "fig_2_99_old.png" not in names  # the earlier run's: gone
    assert (out / "notes.txt").read_text() == "mine\n"  # not a run's: kept
    assert {"log.csv", "stats.json", MANIFEST} <= names
    listed = set(json.loads((out / MANIFEST).read_text())["files"])
    assert listed == names - {MANIFEST, "notes.txt"}
    # --overwrite goes with --out: a default run never reuses a folder.
    assert main(["run", WOOD, "--overwrite", *QUICK]) == 2


def test_a_bad_out_is_a_one_line_error_before_any_work(tmp_path: Path) -> None:
    """Issue 10 item 2: these were found after the whole simulation, with a
    traceback (and `--out ''` fell back to runs/wood without a word)."""
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    outs = ["", "afile", "afile/sub"] + (["/proc/x"] if Path("/proc/self").exists() else [])
    for out in outs:
        proc = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", WOOD, "--out", out,
                               "--max-time", "20"], cwd=tmp_path, capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 2, (out, proc.stderr)
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert json.loads(proc.stderr)["error"] == "OutputPathError", proc.stderr
        assert proc.stdout == ""  # no summary: nothing ran
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # no runs/ either
    assert afile.read_text() == "mine\n"


# -- the API's writers of one file: the same rule ---------------------------------------


def test_the_apis_file_writers_never_replace_an_earlier_file_unasked(tmp_path: Path) -> None:
    """Siblings of item 1 in the API: a log, a figure, a calibration table,
    the URDF and the reproduction report each refuse an existing file (the
    earlier result is left byte for byte) and replace it with overwrite=True."""
    import numpy as np

    import gauche_pin as gp
    from gauche_pin import analysis
    from gauche_pin.analysis.reproduction import write_report
    from gauche_pin.hardware.calibration import ForceCalibration
    from gauche_pin.model import write_model_files
    from gauche_pin.tasks.log import RunLog

    g = gp.main_gauche()
    log = RunLog({"t": np.arange(3.0)}, {"name": "first"})
    log.save(tmp_path / "log")
    first = digest(tmp_path / "log")
    other = RunLog({"t": np.arange(5.0)}, {"name": "second"})
    with pytest.raises(OutputPathError, match="earlier log"):
        other.save(tmp_path / "log")
    assert digest(tmp_path / "log") == first
    other.save(tmp_path / "log", overwrite=True)
    assert RunLog.load(tmp_path / "log").metadata["name"] == "second"

    a = analysis.atlas(g, "v_x", ("x", "y"), ((-0.08, 0.08), (-0.08, 0.08)), n=5)
    png = analysis.plot_atlas(a, tmp_path / "v_x.png", dpi=40)
    before = png.read_bytes()
    with pytest.raises(OutputPathError, match="exists"):
        analysis.plot_atlas(a, png, kind="heatmap", dpi=40)
    assert png.read_bytes() == before
    assert analysis.plot_atlas(a, png, kind="heatmap", dpi=40, overwrite=True).read_bytes() \
        != before
    with pytest.raises(OutputPathError, match="is a folder"):
        analysis.plot_atlas(a, tmp_path, dpi=40)

    table = ForceCalibration.nominal(g.legs)
    path = table.save(tmp_path / "cal.json")
    path.write_text("{}\n")
    with pytest.raises(OutputPathError, match="exists"):
        table.save(path)
    assert path.read_text() == "{}\n"
    assert ForceCalibration.load(table.save(path, overwrite=True)) == table

    urdf, loops = write_model_files(g, tmp_path / "urdf")
    urdf.write_text("edited by hand\n")
    with pytest.raises(OutputPathError, match="exists"):
        write_model_files(g, tmp_path / "urdf")
    assert urdf.read_text() == "edited by hand\n"
    write_model_files(g, tmp_path / "urdf", overwrite=True)
    assert urdf.read_text().startswith("<?xml") and loops.name == "main_gauche.loops.toml"

    docs = tmp_path / "docs"
    (docs).mkdir()
    (docs / "reproduction.md").write_text("mine\n")
    with pytest.raises(OutputPathError, match="exists"):
        write_report(docs, items=[], figures=False)
    assert (docs / "reproduction.md").read_text() == "mine\n"


def test_controllers_are_found_by_name_like_tasks(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Item 14's sibling: load_controller("hybrid_force") from any folder,
    as load_task("contour_wood"); a wrong name lists the shipped ones."""
    from gauche_pin.control import HybridForceController, load_controller
    from gauche_pin.errors import MissingFileError
    from gauche_pin.hardware import Emulator

    robot = Emulator.from_preset("ideal")
    monkeypatch.chdir(tmp_path)
    c = load_controller("hybrid_force", robot=robot)
    assert isinstance(c, HybridForceController)
    by_path = load_controller(ROOT / "controllers" / "hybrid_force.toml", robot=robot)
    assert c.params == by_path.params
    assert isinstance(load_controller("contour_wood.toml", robot=robot), HybridForceController)
    with pytest.raises(MissingFileError, match="hybrid_force") as err:
        load_controller("hybrid_forc")
    assert "load_controller(NAME)" in str(err.value)
