"""The suite's reference scores: the shipped JSON, normalized_score, the generator."""

import json

import pytest

from agents.benchmark import suite_reference as sr
from gear_env import suite


def test_the_shipped_references_cover_every_split_and_meet_the_difficulty_bound():
    data = suite.references()
    assert data["episodes"] == 10 and data["version"] == 0
    for s in suite.SPLITS_V0:
        measured = data["splits"][s.id]
        assert set(measured) == set(sr.controllers_of(s)), s.id
        if s.split != "train":
            # The difficulty target, on the measured data that ships.
            assert measured["no-control"]["regular_fraction"] <= sr.DIFFICULTY, s.id
            assert measured["random"]["regular_fraction"] <= sr.DIFFICULTY, s.id
        ref = data["references"][s.id]
        best = max(r["regular_fraction"] for r in measured.values())
        assert ref["best_regular_fraction"] == best
        assert ref["open"] == (best < sr.OPEN_THRESHOLD)


def test_normalized_score_is_0_at_no_control_and_1_at_the_best_classical():
    refs = suite.references()["references"]
    for s in suite.SPLITS_V0:
        r = refs[s.id]
        assert suite.normalized_score(s.id, r["no_control"]) == 0.0
        if r["best_regular_fraction"] - r["no_control"] >= 0.1:
            assert suite.normalized_score(s.id, r["best_regular_fraction"]) == pytest.approx(1.0)
        else:
            # Degenerate (best ≈ no control): the gap is one episode in ten.
            assert suite.normalized_score(s.id, min(r["no_control"] + 0.1, 1.0)) == pytest.approx(
                (min(r["no_control"] + 0.1, 1.0) - r["no_control"]) / 0.1)


def test_normalized_score_guards_the_degenerate_gap_by_hand(monkeypatch):
    sid = suite.SPLITS[0].id
    fake = {"episodes": 10, "references": {sid: {"no_control": 0.2, "best_regular_fraction": 0.2}}}
    monkeypatch.setattr(suite, "_REFERENCES", fake)
    assert suite.normalized_score(sid, 0.5) == pytest.approx(3.0)  # (0.5 - 0.2) / 0.1
    fake["references"][sid]["best_regular_fraction"] = 0.7
    assert suite.normalized_score(sid, 0.45) == pytest.approx(0.5)


@pytest.mark.parametrize("env_id, value, word", [
    ("gear_env/Nope-v0", 0.5, "env_id"), (suite.SPLITS[0].id, 1.5, "regular_fraction"),
    (suite.SPLITS[0].id, float("nan"), "regular_fraction"),
])
def test_normalized_score_refuses_bad_input(env_id, value, word):
    with pytest.raises(ValueError, match=word):
        suite.normalized_score(env_id, value)


def test_references_pick_the_best_and_label_open():
    data = {"splits": {"a": {"no-control": {"regular_fraction": 0.1},
                             "random": {"regular_fraction": 0.0},
                             "static-detuning": {"regular_fraction": 0.7}},
                       "b": {"no-control": {"regular_fraction": 0.0},
                             "random": {"regular_fraction": 0.0}}}}
    refs = sr.references(data)
    assert refs["a"] == {"no_control": 0.1, "random": 0.0, "best": "static-detuning",
                         "best_regular_fraction": 0.7, "open": True}
    assert refs["b"]["best"] == "no-control" and refs["b"]["open"]


def test_markdown_table_has_a_row_per_split_and_the_open_label():
    text = sr.markdown(suite.references())
    rows = [ln for ln in text.splitlines() if ln.startswith("| `gear_env/")]
    assert len(rows) == len(suite.SPLITS_V0)
    refs = suite.references()["references"]
    for s, row in zip(suite.SPLITS_V0, rows, strict=True):
        assert s.id in row and row.endswith("| — |")
        assert ("(open)" in row) == (refs[s.id]["open"] and s.split != "train")


def test_generator_writes_atomically_and_resumes(tmp_path, monkeypatch):
    split = suite.get("gear_env/Windows-extrap-v0")
    out = tmp_path / "ref.json"
    calls = []

    def fake(s, name, options, episodes):
        calls.append(name)
        return {"regular_fraction": 0.5 if name == "static-detuning" else 0.0,
                "mean_lyapunov": float("nan"), "mean_effort": 0.0, "mean_kpis": {},
                "options": options, "seconds": 0.0}

    monkeypatch.setattr(sr, "evaluate_pair", fake)
    sr.run(2, out, resume=False, only=[split.id])
    data = json.loads(out.read_text())  # NaN was written as null: valid JSON
    assert data["splits"][split.id]["random"]["mean_lyapunov"] is None
    assert data["references"][split.id]["best"] == "static-detuning"
    n = len(calls)
    sr.run(2, out, resume=True, only=[split.id])
    assert len(calls) == n  # nothing re-evaluated
    assert sr.main(["--episodes", "0", "--out", str(out)]) == 2


def test_evaluate_prints_the_normalized_score_of_a_suite_id(capsys):
    from agents import evaluate

    assert evaluate.main(["--agent", "no-control", "--env", "gear_env/Windows-extrap-v0",
                          "--episodes", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    split = suite.get("gear_env/Windows-extrap-v0")
    assert out["seed"] == split.eval_seed
    assert out["normalized_score"] == suite.normalized_score(split.id, out["regular_fraction"])


def test_suite_tasks_score_with_the_suite_normaliser():
    from agents.benchmark import jobs

    task = next(t for t in jobs.suite_tasks(version=0) if t.name == "Fixed-test")
    refs = suite.references()["references"][task.test_env_id]
    assert task.normalize({"regular_fraction": refs["no_control"]}, {}) == 0.0
    assert task.normalize({"regular_fraction": None}, {}) == jobs.SCORE_CLIP[0]
