"""Several seeds of one task (issue 11, item 6): episodes in a process pool,
medians and spreads, the same whatever the pool."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gauche_pin.errors import ConfigurationError, MemoryLimitError, OutputPathError
from gauche_pin.tasks import load_task
from gauche_pin.tasks.batch import batch_memory, run_seeds, show_spread, spread, summary

SHORT = dict(max_time=6.0)  # a few seconds of robot time each, every fault on


def test_spread_is_numpys_median_quartiles_and_range():
    values = [3.0, 1.0, None, 4.0, float("nan"), 1.5, 9.0]
    kept = np.array([3.0, 1.0, 4.0, 1.5, 9.0])
    s = spread(values)
    assert s["n"] == 5
    assert s["median"] == float(np.median(kept)) == 3.0
    assert (s["q1"], s["q3"]) == tuple(float(q) for q in np.percentile(kept, [25, 75]))
    assert (s["min"], s["max"]) == (1.0, 9.0)
    assert spread([None])["median"] is None
    assert show_spread([5.0, 5.2, 5.1], "N") == "5.10 N [5.00, 5.20]"
    assert show_spread([-0.8, -0.9], "%") == "-0.85 % [-0.90, -0.80]"
    assert show_spread([None], "N") == "n/a"


def test_a_batch_is_the_same_in_one_process_and_in_two(tmp_path):
    """Each episode depends on its seed only: serial and pooled batches give
    the same statistics bit for bit, and episode k is `--seed k`'s run."""
    task = load_task("contour_wood").replace(seed=5, **SHORT)
    serial = run_seeds(task, 2, jobs=1)
    pooled = run_seeds(task, 2, jobs=2, out=tmp_path / "b")
    assert serial.seeds == pooled.seeds == (5, 6)
    for a, b in zip(serial.episodes, pooled.episodes, strict=True):
        assert a.stats == b.stats and a.stop == b.stop and a.sim_time == b.sim_time
    alone = task.replace(seed=6).run()
    assert alone.stats == pooled.episodes[1].stats
    assert serial.episodes[0].stats != serial.episodes[1].stats  # seeds do differ
    # the folder: one run per seed, the batch's stats.json and its manifest
    data = json.loads((tmp_path / "b" / "stats.json").read_text())
    assert data["seeds"] == [5, 6] and data["preset"] == "shared_memory"
    assert data["controller"] == "hybrid_force" and data["jobs"] == 2
    median = data["median_and_spread"]["mean_contact_force_N"]
    per = [e["stats"]["mean_contact_force_N"] for e in data["episodes"]]
    assert median["median"] == pytest.approx(float(np.median(per)), rel=1e-15)
    assert median["min"] == min(per) and median["max"] == max(per)
    band = data["median_and_spread"]["bands"][0]
    assert band["percent"]["median"] == pytest.approx(
        float(np.median([e["stats"]["bands"][0]["percent"] for e in data["episodes"]])))
    for s in (5, 6):
        seed_run = json.loads((tmp_path / "b" / f"seed_{s}" / "run.json").read_text())
        assert seed_run["robot"]["seed"] == s
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())["files"]
    assert "stats.json" in manifest and "seed_5/log.csv" in manifest
    text = summary(task, pooled)
    assert "seeds 5-6" in text and "the median over the seeds [min, max]" in text


def test_a_batch_never_writes_over_an_earlier_one(tmp_path):
    task = load_task("contour_wood").replace(**SHORT)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "notes.txt").write_text("mine\n")
    with pytest.raises(OutputPathError, match="already holds"):
        run_seeds(task, 2, out=tmp_path / "b", jobs=1)
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["notes.txt"]


def test_bad_counts_and_memory_are_refused_before_any_episode(tmp_path):
    task = load_task("contour_wood").replace(**SHORT)
    for count in (0, -1, 1.5, True, 10_000):
        with pytest.raises(ConfigurationError, match="seeds"):
            run_seeds(task, count)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="jobs"):
        run_seeds(task, 2, jobs=0)
    long = load_task("contour_wood")
    need = batch_memory(long, 2)
    assert need == int(2 * (1200 / 0.016 + 1) * 64 * 8 * 4)  # 1200 s at 16 ms, two at once
    with pytest.raises(MemoryLimitError, match="2 episodes of wood at once") as err:
        run_seeds(long, 4, jobs=2, memory_limit=need / 2, out=tmp_path / "never")
    assert "--jobs" in str(err.value)
    assert not (tmp_path / "never").exists()  # refused before the folder was made


def test_gauche_pin_run_seeds_prints_medians_and_spreads(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood",
                           "--seeds", "2", "--jobs", "2", "--max-time", "6", "--preset",
                           "ideal"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "wood: contour, ideal link, hybrid_force controller, seeds 0-1"
    assert any(line.startswith("  force, contact points: mean ") and "[" in line
               for line in lines)
    assert proc.stderr.count("seed ") == 2  # one progress line per episode
    run = tmp_path / "runs" / "wood" / "001"
    assert (run / "stats.json").is_file() and (run / "seed_1" / "log.csv").is_file()
    for extra, flag in ((["--view"], "view"), (["--robot", "tcp://127.0.0.1:1", "--token", "x"],
                                                "robot"), ([], "jobs")):
        args = ["--seeds", "2", *extra] if flag != "jobs" else ["--jobs", "2"]
        bad = subprocess.run([sys.executable, "-m", "gauche_pin.cli", "run", "contour_wood",
                              *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1, (flag, bad.stderr)
        assert f"key '{flag}'" in json.loads(bad.stderr)["message"], bad.stderr
    assert sorted(p.name for p in (tmp_path / "runs" / "wood").iterdir()) == ["001", "latest"]


def test_the_single_runs_summary_is_unchanged_by_the_batchs_formatting():
    """The summary lines of one run keep their form (numbers, not ranges)."""
    task = load_task("contour_wood").replace(**SHORT)
    result = task.run()
    text = task.summary(result)
    assert "[" not in text.split("written")[0]
    assert f"{1e3 * result.stats['contour_length_m']:.1f} mm, " in text


def test_a_batch_that_may_not_fit_on_the_disk_is_refused_first(tmp_path, monkeypatch):
    import shutil

    from gauche_pin.tasks.batch import batch_disk

    task = load_task("contour_wood")
    one = batch_disk(task)
    assert one == int((1200 / 0.016 + 1) * 700 + 3_000_000)  # 1200 s of 16 ms rows, figures
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage",
                        lambda path: usage._replace(free=int(2.5 * one)))
    with pytest.raises(OutputPathError, match="3 episodes may write about"):
        run_seeds(task, 3, out=tmp_path / "b", jobs=1)
    assert list((tmp_path / "b").iterdir()) == []


def test_a_script_without_a_main_guard_gets_a_one_line_reason(tmp_path):
    """run_seeds' workers are spawned and import the calling script: one
    without `if __name__ == "__main__":` would start batches in its workers."""
    script = tmp_path / "unguarded.py"
    script.write_text("from gauche_pin.tasks import load_task\n"
                      "from gauche_pin.tasks.batch import run_seeds\n"
                      "task = load_task('contour_wood').replace(max_time=2.0, preset='ideal')\n"
                      "run_seeds(task, 2, jobs=2)\n")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode != 0
    assert "WorkerError" in proc.stderr and "__main__" in proc.stderr.splitlines()[-1]
