"""Every number of the report that a task summary quotes, against the
report's text (RR-1003 §2.5.1), and the summaries quote a run's own link.

The report's text is the seed transcription of RR-1003 part 3. Its §2.5.1
is kept verbatim in ``tests/data/rr1003_2_5_1.txt`` (lines 236-313 of the
transcription, "2.5.1 Quelques expériences" to the end of "2.5.1.3 Clé
plate"), so that these checks run on a clone; when the whole transcription
is at hand (``RR1003_TEXT``, or the shared seed folder next to the clone),
the excerpt is checked to be a verbatim part of it and the checks read the
transcription itself.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gauche_pin.hardware.params import PRESETS
from gauche_pin.simulation.tooling import FITTED_PRESETS
from gauche_pin.tasks import RunLog, TaskResult, contour_stats, load_task
from gauche_pin.tasks.contour import REPORT_FIGURES
from gauche_pin.tasks.post.report import LINK_FRENCH, LINK_WORDS, ReportRun, link_of

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / "tests" / "data" / "rr1003_2_5_1.txt"
SEED_NAME = "merlet-1989-parallel-manipulators-part3-applications.txt"
HEADING = re.compile(r"^(\d+(?:\.\d+)+) \S")


def _seed() -> Path | None:
    """The whole transcription, when it is at hand."""
    candidates = [os.environ.get("RR1003_TEXT"), ROOT.parent / "shared" / "seed" / SEED_NAME,
                  Path("/work/shared/seed") / SEED_NAME]
    for c in candidates:
        if c and Path(c).is_file():
            return Path(c)
    return None


def report_text() -> str:
    seed = _seed()
    return (seed if seed is not None else EXCERPT).read_text(encoding="utf-8")


def section(text: str, number: str) -> str:
    """The text of section ``number`` (its heading to the next heading of any
    level), its whitespace runs made single spaces."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines)
                  if "\t" not in line and HEADING.match(line)
                  and HEADING.match(line).group(1) == number), None)  # type: ignore[union-attr]
    assert start is not None, f"no section {number} in the report's text"
    end = next((j for j in range(start + 1, len(lines))
                if "\t" not in lines[j] and HEADING.match(lines[j]) and len(lines[j]) < 80),
               len(lines))
    return " ".join(" ".join(lines[start:end]).split())


def _figures() -> list[tuple[str, ReportRun, object]]:
    return [(obj, run, figure) for obj, runs in REPORT_FIGURES.items() for run in runs
            for figure in run.figures]


def test_the_excerpt_is_the_reports_text():
    seed = _seed()
    if seed is None:
        pytest.skip("the whole transcription is not at hand; the excerpt is used as it is")
    assert EXCERPT.read_text(encoding="utf-8") in seed.read_text(encoding="utf-8")


@pytest.mark.parametrize("obj, run, figure", _figures(),
                         ids=lambda x: getattr(x, "key", getattr(x, "link", x)))
def test_every_quoted_report_figure_is_printed_in_its_section(obj, run, figure):
    """The number with its unit is in the quoted sentence, and the sentence
    is in the report's section the figure cites."""
    text = section(report_text(), run.section)
    assert " ".join(figure.quote.split()) in text, (run.section, figure.quote)
    number = re.escape(f"{figure.value:g}")
    assert re.search(rf"(?<![\d.]){number}\s*{re.escape(figure.unit)}", figure.quote), (
        f"{figure.value:g} {figure.unit} is not in {figure.quote!r}")


@pytest.mark.parametrize("obj, run", [(o, r) for o, runs in REPORT_FIGURES.items()
                                      for r in runs], ids=lambda x: getattr(x, "link", x))
def test_each_report_run_is_on_the_link_its_section_names(obj, run):
    text = section(report_text(), run.section)
    assert LINK_FRENCH[run.link] in run.link_quote
    assert " ".join(run.link_quote.split()) in text
    # A run's set-point, speed and statistics: one of each at most.
    keys = [f.key for f in run.figures]
    assert len(keys) == len(set(keys)) and {"setpoint", "speed"} <= set(keys)
    assert run.link in LINK_WORDS and run.link in PRESETS


def test_the_coil_excess_is_the_reports_mean_over_its_setpoint():
    """§2.5.1.1's 72 % and 33 % follow from its contact means and set-points
    (7.74 N over 4.5 N, 6.68 N over 5 N): each is quoted on its own link."""
    for run in REPORT_FIGURES["contactor_coil"]:
        mean, excess = run.get("mean_contact"), run.get("excess")
        assert mean is not None and excess is not None
        assert 100.0 * (mean.value - run.setpoint) / run.setpoint == pytest.approx(
            excess.value, abs=1.0), run.link


# -- the summaries quote their own link's figures ------------------------------------------


def _result(task, link_period: float, robot: dict | None = None) -> TaskResult:
    """A short synthetic run of ``task``'s object at the report's 5 N."""
    n = 200
    rng = np.random.default_rng(3)
    log = RunLog({"t": np.arange(n) * link_period, "mode": np.ones(n),
                  "u": np.linspace(0.0, 0.01, n), "v": np.zeros(n),
                  "force": 5.0 + rng.normal(0.0, 1.0, n)},
                 {"force_setpoint": 5.0, "speed": 4e-4, "contact_threshold": 1.0,
                  "link_period": link_period,
                  "robot": robot if robot is not None else {"robot": "emulator"}})
    return TaskResult(log, contour_stats(log).as_dict(), (), "stop distance", 10.0, 1.0)


@pytest.mark.parametrize("name", ["contour_coil", "contour_wood", "contour_spanner"])
@pytest.mark.parametrize("preset", list(PRESETS))
def test_a_summary_quotes_the_report_only_on_the_runs_link_and_fitted_hardware(name, preset):
    """The report's figures are quoted beside a run only on the report's
    link and on the hardware fitted to them; an idealised preset on that
    link names the fitted preset instead."""
    task = load_task(ROOT / "controllers" / f"{name}.toml")
    text = task.summary(_result(task, PRESETS[preset].link_period,
                                {"robot": "emulator", "preset": preset}))
    runs = REPORT_FIGURES[task.params.object]
    link = FITTED_PRESETS.get(preset, preset)
    own = next((r for r in runs if r.link == link), None)
    quoted = re.findall(r"\(report: ([^)]*)\)", text)
    if own is None:
        assert quoted == [] and "another link" in text, text
        return
    if preset not in FITTED_PRESETS:
        fitted = next(f for f, lk in FITTED_PRESETS.items() if lk == preset)
        assert quoted == [] and f"--preset {fitted}" in text and "idealised" in text, text
        return
    assert f"§{own.section}, {LINK_WORDS[link]}" in text
    expected = {f.text for f in own.figures if f.key not in ("setpoint", "speed")}
    assert set(quoted) == expected, text
    others = {f.text for r in runs if r is not own for f in r.figures} - {
        f.text for f in own.figures}
    assert not set(quoted) & others
    assert "--seeds 10" in text  # one episode is not a statistic


def test_a_real_robots_run_is_compared_with_the_report():
    """Real hardware (a robot with no emulator preset) is what the report
    measured: its figures are quoted; a served emulator's preset decides."""
    task = load_task(ROOT / "controllers" / "contour_wood.toml")
    period = PRESETS["shared_memory"].link_period
    assert "(report: 5.8 N)" in task.summary(_result(task, period, {"robot": "main_gauche"}))
    served = {"robot": "remote", "server": {"preset": "shared_memory"}}
    assert "(report:" not in task.summary(_result(task, period, served))
    served = {"robot": "remote", "server": {"preset": "hardware_1989+overrides"}}
    assert "(report: 5.8 N)" in task.summary(_result(task, period, served))


def test_the_serial_links_coil_summary_quotes_the_serial_links_figures(tmp_path):
    """The issue's case: ``--preset hardware_1989_serial`` on the coil compared
    with the report's serial-link 72 % and 7.74 N (§2.5.1.1), at F_d 4.5 N and
    0.03 cm/s, never with the bus-to-bus 33 %, 49.4 % and 6.68 N."""
    proc = subprocess.run(
        [sys.executable, "-m", "gauche_pin.cli", "run",
         str(ROOT / "controllers" / "contour_coil.toml"), "--quiet", "--preset",
         "hardware_1989_serial", "--distance", "0.003", "--out", str(tmp_path / "coil")],
        capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "(report: 7.74 N)" in out and "(report: 72 %)" in out, out
    assert "§2.5.1.1, serial link, F_d 4.5 N, V_d 0.03 cm/s" in out, out
    for wrong in ("6.68", "33 %", "49.4", "12.1"):
        assert wrong not in out, out


def test_a_log_names_its_link_by_period_or_preset():
    assert link_of({"link_period": PRESETS["serial_link"].link_period}) == "serial_link"
    assert link_of({"link_period": PRESETS["ideal"].link_period}) is None
    assert link_of({"robot": {"preset": "shared_memory+overrides"}}) == "shared_memory"
    assert link_of({"robot": {"robot": "remote", "server": {"preset": "serial_link"}}}) == (
        "serial_link")
    assert link_of({}) is None
    assert math.isnan(ReportRun("2.5.1.2", "shared_memory", "", ()).setpoint)
