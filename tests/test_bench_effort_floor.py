"""benchmarks/effort_floor.py (a run against the floor, its table, its bad input); its siblings' --table."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "effort_floor.py"
sys.path.insert(0, str(SCRIPT.parent))  # the script imports its sibling _results
_spec = importlib.util.spec_from_file_location("effort_floor", SCRIPT)
ef = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ef)


def test_an_lqr_run_is_scored_against_the_floor_at_its_omega0():
    cell = ef.score_run("gear_env/Fixed-test-small-v1", "lqr", "lqr", 1, 2_000_000, {})
    (ep,) = cell["episodes"]
    assert ep["omega0"] == pytest.approx(1.2) and ep["floor_period"] == 4
    assert ep["floor"] == pytest.approx(0.110, abs=0.001)  # lqg_floor, true state, period 4
    assert ep["regular"] and 0 < ep["held_effort"] <= 1 and 0 < ep["effort"] <= 1
    s = ef.summary(cell)
    assert s["ratio"] == pytest.approx(s["held"] / s["floor"])
    row = ef.table({"cells": {"k": cell}}).splitlines()[-1]
    assert row.startswith("| Fixed-test-small-v1 | lqr | 1 | 1.00 |") and row.endswith("x |")
    json.dumps(cell, allow_nan=False)  # strict JSON


def test_no_runs_is_one_sentence_and_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--runs", str(tmp_path), "--out",
                           str(tmp_path / "o.json")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "holds no run of 'sac-obs-economy'" in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("script", ["effort_floor.py", "sensing_observability.py", "ceilings_plant.py",
                                    "residual_gauge.py"])
def test_table_without_its_results_file_is_one_sentence_and_exit_2(tmp_path, script):
    bad = tmp_path / "o.json"
    for content in (None, "{not json"):
        if content is not None:
            bad.write_text(content)
        proc = subprocess.run([sys.executable, str(SCRIPT.parent / script), "--table", "--out", str(bad)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and f"--out '{bad}'" in proc.stderr
        assert "Traceback" not in proc.stderr


def test_the_published_sensing_floor_lists_every_orbit_found():
    proc = subprocess.run([sys.executable, str(SCRIPT.parent / "sensing_observability.py"), "--table"],
                          capture_output=True, text=True, timeout=120, cwd=SCRIPT.parent.parent)
    assert proc.returncode == 0, proc.stderr
    rows = [r for r in proc.stdout.splitlines() if r.startswith("| period ")]
    assert [r.split(" | ")[0] for r in rows] == [
        "| period 1a", "| period 2a", "| period 4a", "| period 8a", "| period 12a", "| period 12b"]
    # lqr's own design is the period-4 orbit; the "-p12" agents design on period 12a
    assert "| lqr, lqr-ekf |" in rows[2] and "| lqr-p12, lqr-ekf-p12 |" in rows[4]


def test_residual_gauge_scores_one_cell_with_its_residual(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("residual_gauge", SCRIPT.parent / "residual_gauge.py")
    gauge = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gauge)
    monkeypatch.setattr(gauge, "SPLITS", ("gear_env/Fixed-test-small-v1",))
    monkeypatch.setattr(gauge, "AGENTS", ("no-control",))
    out = tmp_path / "g.json"
    assert gauge.main(["--episodes", "1", "--out", str(out)]) == 0
    cell = json.loads(out.read_text())["cells"]["gear_env/Fixed-test-small-v1 | no-control"]
    # no control: an episode's return is minus its residuals (effort weight 0), all chaotic
    assert cell["regular_fraction"] == 0.0 and cell["mean_residual_regular"] is None
    assert 0.03 < cell["mean_residual"] < 0.1 and cell["seed"] == 2_000_000
    assert "| Fixed-test-small-v1 | no-control | 0.00 |" in gauge.gauge_table(json.loads(out.read_text()))
