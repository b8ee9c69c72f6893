"""Suite v1 (issue 20): the small-authority tier, its references and the feasibility map."""

import json
from pathlib import Path

import pytest

from agents.benchmark import feasibility as fz
from agents.benchmark import suite_reference as sr
from gear_env import suite

FEASIBILITY = Path(__file__).resolve().parents[1] / "docs" / "results" / "feasibility.json"


def test_v1_ids_are_versioned_labelled_and_v0_is_kept():
    assert suite.VERSION == 1
    v0 = [s for s in suite.SPLITS if s.version == 0]
    assert tuple(v0) == suite.SPLITS_V0 and all(s.id.endswith("-v0") for s in v0)
    for s in suite.SPLITS_V1:
        assert s.id.endswith("-v1") and s.tier == "small-authority" and s.ceiling
        if s.kwargs.get("control") == "damping":
            assert s.kwargs["max_damping"] == suite.V1_DAMPING_BUDGET
        else:
            assert s.kwargs["max_detuning"] == suite.V1_MAX_DETUNING
        assert s.kwargs["variance"] == suite.V1_NOISE
        assert (s.generalisation in ("interpolation", "extrapolation")) == (s.split != "train")
        assert s.task in suite.TASKS_V1
    assert {s.task for s in suite.splits_of("Fixed", version=1)} == {"Fixed"}
    with pytest.raises(ValueError, match="suite v1"):
        suite.splits_of("RunUp", version=1)


def test_suite_json_gives_version_tier_and_ceiling(capsys):
    from gear_env.cli import main

    assert main(["suite", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["id"] for r in rows] == [s.id for s in suite.SPLITS]
    for r, s in zip(rows, suite.SPLITS, strict=True):
        assert r["version"] == s.version and r["tier"] == s.tier
        assert r["ceiling"] == (s.ceiling or suite.references()["references"][s.id]["best"])


def test_every_v1_test_split_is_a_measured_cell_and_meets_both_rules():
    data = json.loads(FEASIBILITY.read_text())
    assert data["episodes"] == 20
    for s in suite.SPLITS_V1:
        if s.split == "train":
            continue
        key = sr.v1_cell(s)
        cell = data["cells"][key]
        open_ = [cell[n]["regular_fraction"] for n in fz.controllers_of(fz.parse_key(key)[1])[1]]
        assert max(open_) <= fz.MAX_OPEN, s.id
        assert cell[s.ceiling]["regular_fraction"] >= fz.MIN_CEILING, s.id


def test_shipped_v1_references_are_the_feasibility_map_and_v0_is_untouched():
    shipped = suite.references()
    # Exactly the map's block, with the measured observation-only baselines kept beside it.
    assert shipped["v1"] == sr.v1_block(json.loads(FEASIBILITY.read_text()),
                                        shipped["v1"]["baselines"])
    assert all(sid.endswith("-v0") for sid in shipped["splits"])
    for sid, r in shipped["v1"]["references"].items():
        assert r["feasible"] and r["ceiling"] == suite.get(sid).ceiling
        assert suite.normalized_score(sid, r["no_control"]) == 0.0
        assert suite.normalized_score(sid, r["ceiling_regular_fraction"]) == pytest.approx(1.0)


def test_a_split_whose_keywords_are_not_a_cell_is_refused():
    import dataclasses

    s = suite.get("gear_env/Fixed-test-small-v1")
    other = dataclasses.replace(s, kwargs={**s.kwargs, "omega0": 1.21})
    with pytest.raises(ValueError, match="not those of any feasibility cell"):
        sr.v1_cell(other)


def test_verdict_and_pruning_rules():
    ok = {"regular_fraction": 0.0}
    cell = {"no-control": ok, "lqr": {"regular_fraction": 0.9},
            "ogy-saturated": {"regular_fraction": 0.5}, "random": ok,
            **{f"constant:{a:g}": ok for a in fz.CONSTANT_GRID}}
    assert fz.verdict(cell, "Fixed")[0] == "feasible"
    cell["constant:-1"] = {"regular_fraction": 0.35}
    assert fz.verdict(cell, "Fixed")[:2] == ("open-wins", 0.35)
    assert fz.verdict({"no-control": ok, "lqr": {"regular_fraction": 0.75},
                       "ogy-saturated": ok}, "Fixed")[0] == "no-ceiling"
    assert fz.verdict({"no-control": ok, "lqr": {"regular_fraction": 0.9}}, "Fixed")[0] == (
        "incomplete")


def test_feasibility_resumes_prunes_and_writes_atomically(tmp_path, monkeypatch):
    calls = []

    def fake(key, name, episodes):
        calls.append(name)
        frac = {"lqr": 1.0, "constant:-0.5": 0.5}.get(name, 0.0)
        return {"regular_fraction": frac, "mean_lyapunov": 0.0, "mean_effort": 0.0,
                "episodes": episodes, "seconds": 0.0}

    monkeypatch.setattr(fz, "measure", fake)
    out = tmp_path / "f.json"
    key = fz.cell_key("default", "Fixed", 0.01, 5.22e-5)
    fz.run_cell(out, key, 2)
    cell = json.loads(out.read_text())["cells"][key]
    assert calls[:3] == ["no-control", "lqr", "ogy-saturated"]
    assert "constant:-0.5" in calls and cell["constant:-0.25"] == "pruned"  # decided
    n = len(calls)
    fz.run_cell(out, key, 2)
    assert len(calls) == n  # nothing re-measured
    fz.report(out)
    assert "open-wins" in out.with_suffix(".md").read_text() and out.with_suffix(".png").is_file()


@pytest.mark.parametrize("argv, word", [
    (["--cell", "nope"], "--cell"), (["--cell", "default|Nope|0.01|0"], "task"),
    (["--cell", "default|Fixed|-1|0"], "authority"), (["--episodes", "0"], "--episodes"),
])
def test_feasibility_bad_input_is_one_sentence(argv, word, capsys, tmp_path):
    assert fz.main([*argv, "--out", str(tmp_path / "x.json"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) == 1


def test_every_v1_test_split_has_every_observation_baseline_and_the_best_is_the_max():
    from agents.controllers import CONTROLLER_READS

    block = suite.references()["v1"]
    tests = [s for s in suite.SPLITS_V1 if s.split != "train"]
    assert set(block["references"]) == set(block["baselines"]) == {s.id for s in tests}
    for s in tests:
        recs, ref = block["baselines"][s.id], block["references"][s.id]
        assert set(recs) == set(sr.V1_BASELINES), s.id
        for name, rec in recs.items():
            assert 0.0 <= rec["regular_fraction"] <= 1.0, (s.id, name)
            assert rec["episodes"] == 20 and rec["seed"] == s.eval_seed == suite.TEST_SEED
            assert rec["reads"] == CONTROLLER_READS[name] == "observation"
            assert rec["options"] == sr.v1_baseline_options(s, name)
        for name in ("best-constant", "ogy-delay"):  # tuned on the task's train split only
            assert recs[name]["agent"]["train_env"] == suite.splits_of(s.task, 1)[0].id
            assert recs[name]["agent"]["train_env"].endswith("-train-small-v1")
        fr = {n: r["regular_fraction"] for n, r in recs.items()}
        assert ref["observation"] == fr
        assert ref["best_observation"]["regular_fraction"] == max(fr.values())
        assert fr[ref["best_observation"]["name"]] == max(fr.values())


def test_v1_baselines_resume_and_leave_v0_and_the_cells_alone(tmp_path, monkeypatch):
    shipped = suite.references()
    start = {**shipped, "v1": sr.v1_block(json.loads(FEASIBILITY.read_text()))}
    out = tmp_path / "ref.json"
    out.write_text(json.dumps(start))
    calls = []

    def fake(split, name, episodes):
        calls.append((split.id, name))
        return {"regular_fraction": 0.25 if name == "ogy-delay" else 0.05,
                "episodes": episodes, "seed": split.eval_seed}

    monkeypatch.setattr(sr, "evaluate_v1_baseline", fake)
    only = ["gear_env/Fixed-test-small-v1"]
    sr.run_v1_baselines(out, 3, only)
    assert {n for _, n in calls} == set(sr.V1_BASELINES) and len(calls) == 4
    data = json.loads(out.read_text())
    assert {k: x for k, x in data.items() if k != "v1"} == {
        k: x for k, x in shipped.items() if k != "v1"}  # v0 untouched
    assert data["v1"]["splits"] == start["v1"]["splits"]  # the cells' numbers untouched
    ref = data["v1"]["references"][only[0]]
    assert ref["best_observation"] == {"name": "ogy-delay", "regular_fraction": 0.25}
    assert ref["no_control"] == start["v1"]["references"][only[0]]["no_control"]
    other = data["v1"]["references"]["gear_env/Damping-test-small-v1"]
    assert other["best_observation"] is None and other["observation"] == {}
    sr.run_v1_baselines(out, 3, only)
    assert len(calls) == 4  # resumed: nothing re-measured
    sr.run_v1_baselines(out, 4, only)
    assert len(calls) == 8  # another episode count is another measurement
    text = sr.markdown_v1(data)
    assert "best non-privileged classical" in text and "`ogy-delay` 0.25" in text
    assert "not trained yet" in text and "`lqr` reads model+true state" in text
    assert "not measured" in text  # the splits without baselines say so


def test_v1_baselines_need_the_v1_block(tmp_path, capsys):
    out = tmp_path / "ref.json"
    out.write_text(json.dumps({"version": 0, "splits": {}}))
    assert sr.main(["--v1-baselines", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--v1-from" in err and len(err.strip().splitlines()) == 1


#: The benchmark results the suite tables' "best trained" column reads, in this order
#: (docs/TRAINING.md's command).
RESULTS_FILES = ("v0/results.json", "results.json", "from-scratch/results.json",
                 "from-scratch-td3/results.json", "sensing-teacher/results.json")


def test_the_docs_show_the_shipped_v1_tables():
    root = Path(__file__).resolve().parents[1]
    data = suite.references()
    # The best-trained column is the published benchmarks' best: v1's, v0's (the earlier
    # run) and the from-scratch runs of issue 27 (docs/results/from-scratch*.md).
    results = [json.loads((root / "docs" / "results" / f).read_text())
               for f in RESULTS_FILES]
    table = sr.markdown_v1(data, results).split("\n\n")[0]
    assert "not trained yet" not in table
    for doc in ("README.md", "docs/SUITE.md"):
        assert table in (root / doc).read_text(), doc
    assert sr.markdown_v1_baselines(data) in (root / "docs" / "SUITE.md").read_text()
