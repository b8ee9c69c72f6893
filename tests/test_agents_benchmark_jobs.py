"""agents.benchmark on the job layer: tasks as data, resume after a kill, local == ray."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import pytest

from agents import envs as agent_envs
from agents.benchmark import driver as bm
from agents.benchmark import jobs as bench_jobs
from agents.benchmark import report

ROOT = Path(__file__).resolve().parents[1]
TASK = "frequency-omega1.2-var0.00522"
# A v0 task: --no-suite (the suite is the CLI's default).
CLASSICAL_ONLY = ["--no-suite", "--tasks", TASK, "--agents", "no-control", "--seeds", "3",
                  "--episodes", "2", "--reps", "200", "--no-progress"]


def _cli(*args, **kw):
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen([sys.executable, "-m", "agents.benchmark", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_default_tasks_are_todays_env_configurations():
    tasks = bench_jobs.default_tasks()
    assert len(tasks) == 20 and len({t.name for t in tasks}) == 20
    t = next(t for t in tasks if t.name == TASK)
    assert t.train_kwargs == t.test_kwargs == {"omega0": 1.2, "variance": 0.00522, "control": "frequency"}
    assert t.eval_seed == agent_envs.HELD_OUT_SEED and t.episodes == 10
    assert "max-damping" in next(t for t in tasks if t.name.startswith("damping")).controllers
    assert "max-damping" not in t.controllers


def test_reference_score_is_zero_at_no_control_and_one_at_the_best_classical():
    norm = bench_jobs.reference_score(episodes=10)
    refs = {"no-control": {"regular_fraction": 0.2}, "static-detuning": {"regular_fraction": 0.7}}
    assert norm({"regular_fraction": 0.2}, refs) == 0.0
    assert norm({"regular_fraction": 0.7}, refs) == 1.0
    assert norm({"regular_fraction": 0.45}, refs) == pytest.approx(0.5)
    assert norm({"regular_fraction": None}, refs) == bench_jobs.SCORE_CLIP[0]  # a diverged run
    flat = {"no-control": {"regular_fraction": 0.5}, "random": {"regular_fraction": 0.5}}
    assert norm({"regular_fraction": 1.0}, flat) == bench_jobs.SCORE_CLIP[1]  # gap floored at 1/episodes


def test_a_suite_plugs_in_its_own_tasks_and_normaliser(tmp_path):
    def suite_score(metrics, references):
        return float(metrics["mean_effort"] == 0.0)  # stands in for a suite's normalized_score

    task = bench_jobs.Task("suite-task-1", agent_envs.DEFAULT_ENV_ID, {"control": "frequency"},
                   agent_envs.DEFAULT_ENV_ID, {"control": "frequency", "omega0": 0.64}, eval_seed=123,
                   episodes=1, normalize=suite_score, controllers=("no-control", "static-detuning"))
    res = bm.run_benchmark(tmp_path, tasks=[task], agents=["no-control"], seeds=2, workers=1, reps=100)
    assert [t["name"] for t in res["tasks"]] == ["suite-task-1"]
    assert res["runs"]["no-control"]["scores"] == [[1.0], [1.0]]  # no control → zero effort
    jobs = {(j["agent"], j["run"]): j for j in res["jobs"]}
    assert jobs[("no-control", 1)]["metrics"]["seed"] == 124  # classical run 1: next seed block
    # Beside the agents, the best classical controller of each kind (static-detuning reads the model).
    assert set(res["aggregate"]) == {"no-control", "static-detuning", report.BEST_OBSERVATION,
                                     report.BEST_PRIVILEGED}
    assert res["best_classical"] == {report.BEST_OBSERVATION: ["no-control"],
                                     report.BEST_PRIVILEGED: ["static-detuning"]}


def test_suite_v1_is_the_default_with_observation_only_references_and_its_ceilings():
    from agents.controllers import CONTROLLER_READS
    from gear_env import suite

    tasks = bench_jobs.suite_tasks()
    assert [t.test_env_id for t in tasks] == [s.id for s in suite.SPLITS_V1 if s.split != "train"]
    for t in tasks:
        split = suite.get(t.test_env_id)
        assert t.controllers[-1] == split.ceiling and "true state" in CONTROLLER_READS[split.ceiling]
        assert all(CONTROLLER_READS[c] == "observation" for c in t.controllers[:-1])
        assert t.train_env_id == suite.splits_of(split.task, 1)[0].id
        assert t.normalize({"regular_fraction": 0.0}, {}) == 0.0  # v1: no control scores 0


def test_the_registered_suite_is_a_task_list(tmp_path):
    tasks = bench_jobs.suite_tasks(episodes=1, version=0)
    names = [t.name for t in tasks]
    assert "Fixed-test" in names and "Windows-test-extrapolated" in names
    fixed = next(t for t in tasks if t.name == "Fixed-test")
    assert fixed.train_env_id.endswith("Fixed-train-v0") and fixed.test_env_id.endswith("Fixed-test-v0")
    from gear_env import suite

    assert fixed.eval_seed == suite.TEST_SEED
    assert "max-damping" in next(t for t in tasks if t.name == "Damping-test").controllers
    # The seed is the task's, whatever its references: no-control alone shows it.
    alone = dataclasses.replace(fixed, controllers=("no-control",))
    res = bm.run_benchmark(tmp_path, tasks=[alone], agents=["no-control"], seeds=1, workers=1, reps=100)
    assert res["jobs"][0]["metrics"]["seed"] == suite.TEST_SEED


def test_a_killed_benchmark_resumes_to_the_same_results(tmp_path):
    ref = _cli("--out", str(tmp_path / "ref"), "--runs", str(tmp_path / "runs"), "--workers", "1",
               *CLASSICAL_ONLY)
    assert ref.wait(timeout=300) == 0, ref.stderr.read()
    out = tmp_path / "killed"
    proc = _cli("--out", str(out), "--runs", str(tmp_path / "runs"), "--workers", "1", *CLASSICAL_ONLY,
                start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((out / "jobs").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, as a kill -9 would
    proc.wait()
    n_before = len(list((out / "jobs").glob("*.json")))
    assert 1 <= n_before < 12 and not (out / "results.json").exists()
    again = _cli("--out", str(out), "--runs", str(tmp_path / "runs"), "--workers", "2", "--resume",
                 *CLASSICAL_ONLY)
    assert again.wait(timeout=300) == 0
    err = again.stderr.read()
    assert f"({n_before} done before), running {12 - n_before}" in err, err
    assert (out / "results.json").read_bytes() == (tmp_path / "ref" / "results.json").read_bytes()


def test_a_job_count_limit_stops_and_resume_finishes(tmp_path):
    kw = dict(tasks=bm.select_tasks(bench_jobs.default_tasks(episodes=1), TASK), agents=["no-control"],
              seeds=2, workers=1, reps=100, runs=tmp_path / "runs")
    assert bm.run_benchmark(tmp_path / "a", max_jobs=3, **kw) is None
    assert len(list((tmp_path / "a" / "jobs").glob("*.json"))) == 3
    resumed = bm.run_benchmark(tmp_path / "a", resume=True, **kw)
    whole = bm.run_benchmark(tmp_path / "b", **kw)
    assert resumed == whole
    # timing.json counts the wall time of both calls, the slice and the resume.
    timing = json.loads((tmp_path / "a" / "timing.json").read_text())
    assert [c["jobs_run"] for c in timing["calls"]] == [3, len(timing["jobs"]) - 3]
    assert timing["wall_seconds_all_calls"] == pytest.approx(
        sum(c["wall_seconds"] for c in timing["calls"]), abs=0.11)
    assert timing["wall_seconds_all_calls"] > timing["wall_seconds_this_call"] > 0
    assert [c["jobs_run"] for c in json.loads((tmp_path / "b" / "timing.json").read_text())["calls"]] \
        == [len(timing["jobs"])]
    assert (tmp_path / "a" / "results.json").read_bytes() == (tmp_path / "b" / "results.json").read_bytes()
    md = (tmp_path / "a" / "RESULTS.md").read_text()
    assert "| static-detuning | 2 |" in md and (tmp_path / "a" / "aggregate.png").is_file()
    (tmp_path / "a" / "RESULTS.md").unlink()
    assert bm.main(["--out", str(tmp_path / "a"), "--render-only"]) == 0
    assert (tmp_path / "a" / "RESULTS.md").read_text() == md


def test_a_published_grid_without_its_job_files_gains_seeds_without_rerunning(tmp_path):
    # jobs/ is git-ignored: a fresh checkout has results.json and timing.json only.
    kw = dict(tasks=bm.select_tasks(bench_jobs.default_tasks(episodes=1), TASK), agents=["no-control"],
              workers=1, reps=100, runs=tmp_path / "runs")
    bm.run_benchmark(tmp_path / "a", seeds=1, **kw)
    shutil.rmtree(tmp_path / "a" / "jobs")
    grown = bm.run_benchmark(tmp_path / "a", seeds=2, resume=True, **kw)
    whole = bm.run_benchmark(tmp_path / "b", seeds=2, **kw)
    assert grown == whole
    calls = json.loads((tmp_path / "a" / "timing.json").read_text())["calls"]
    n = len(whole["jobs"])
    assert [c["jobs_run"] for c in calls] == [n // 2, n // 2]  # only the second seed ran
    assert (tmp_path / "a" / "results.json").read_bytes() == (tmp_path / "b" / "results.json").read_bytes()


def test_a_learned_run_is_restored_with_its_curve_and_only_at_its_own_budget(tmp_path):
    tasks = bm.select_tasks(bench_jobs.default_tasks(episodes=1), TASK)
    kw = dict(tasks=tasks, agents=["sac", "no-control"], seeds=1, reps=100, workers=1,
              runs=tmp_path / "runs")
    bm.run_benchmark(tmp_path, budgets={"sac": 2112}, **kw)
    published = (tmp_path / "results.json").read_bytes()
    # Resumed under another --runs, its job files are the same jobs: nothing reruns.
    bm.run_benchmark(tmp_path, budgets={"sac": 2112}, resume=True,
                     **{**kw, "runs": tmp_path / "elsewhere"})
    assert json.loads((tmp_path / "timing.json").read_text())["calls"][-1]["jobs_run"] == 0
    assert (tmp_path / "results.json").read_bytes() == published
    shutil.rmtree(tmp_path / "jobs")
    shutil.rmtree(tmp_path / "runs")  # the trained model is not needed to restore its job
    again = bm.run_benchmark(tmp_path, budgets={"sac": 2112}, resume=True, **kw)
    assert (tmp_path / "results.json").read_bytes() == published
    assert again["curves"]["runs"][0]["budgets"] == [2112]
    assert json.loads((tmp_path / "timing.json").read_text())["calls"][-1]["jobs_run"] == 0
    # Another budget is another job: the published run is not taken for it.
    other = bench_jobs.job_specs(tasks, ["sac", "no-control"], 1, {"sac": 2176}, tmp_path / "runs")
    restored = bench_jobs._load_published(tmp_path, other)
    assert sorted(other[i]["agent"] for i in restored) == sorted(
        s["agent"] for s in other if s["kind"] == "classical")
    # A run published without its curve is not taken for a spec that wants one.
    longer = bench_jobs.job_specs(tasks, ["sac"], 1, {"sac": 2112}, tmp_path / "runs")
    pub = json.loads(published)
    pub["budgets"]["sac"] = longer[0]["budget"] = 20_480  # a budget with checkpoints
    (tmp_path / "results.json").write_text(json.dumps(pub))
    assert longer[0]["agent"] == "sac" and 0 not in bench_jobs._load_published(tmp_path, longer)
    assert list(bench_jobs._load_published(tmp_path, [{**longer[0], "curves": False}])) == [0]


@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def test_local_and_ray_give_bit_identical_results_with_training(tmp_path, ray_session):
    # SAC past its learning_starts (2048): real gradient steps, two training seeds. The
    # budget is a whole number of the entry's 64-env vector steps (33).
    kw = dict(tasks=bm.select_tasks(bench_jobs.default_tasks(episodes=2), TASK), agents=["sac"], seeds=2,
              budgets={"sac": 2112}, reps=200, runs=tmp_path / "runs")
    local = bm.run_benchmark(tmp_path / "local", workers=1, **kw)
    remote = bm.run_benchmark(tmp_path / "ray", backend="ray", **kw)
    assert local["runs"]["sac"]["scores"] == remote["runs"]["sac"]["scores"]
    assert (tmp_path / "local" / "results.json").read_bytes() == \
        (tmp_path / "ray" / "results.json").read_bytes()
    sac = [j for j in local["jobs"] if j["agent"] == "sac"]
    assert [j["train"]["steps"] for j in sac] == [2112, 2112]
    assert sac[0]["metrics"]["seed"] == sac[1]["metrics"]["seed"] == agent_envs.HELD_OUT_SEED
    assert "sac" in local["aggregate"] and local["aggregate"]["sac"]["runs"] == 2
    assert "**Training budgets: sac 2,112 steps" in (tmp_path / "ray" / "RESULTS.md").read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--backend", "ray", "--address", "nowhere"], "`address` must be 'auto' or HOST:PORT"),
     (["--address", "auto"], "needs `--backend` 'ray'"),
     (["--backend", "slurm"], "`--backend` must be one of 'local', 'ray'"),
     (["--budget", "ppo"], "`--budget` items must be ALGO=STEPS"),
     (["--budget", "dqn=5"], "`--budget` must be one of"),
     (["--budget", "ppo=-3"], "`--budget ppo` must be an integer >= 1"),
     (["--tasks", "no-such-task"], "`--tasks` item 'no-such-task' matches no task"),
     (["--agents", "ppo,dqn"], "`--agents` must be one of"),
     (["--seeds", "0"], "`--seeds` must be an integer >= 1"),
     (["--version", "2"], "`--version` must be one of 0, 1")],
)
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    assert bm.main(["--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "jobs").exists()


def test_list_tasks_prints_every_task_name(capsys):
    assert bm.main(["--out", "unused", "--list-tasks"]) == 0  # the suite is the default
    assert capsys.readouterr().out.split() == [t.name for t in bench_jobs.suite_tasks()]
    assert bm.main(["--out", "unused", "--version", "0", "--list-tasks"]) == 0
    assert capsys.readouterr().out.split() == [t.name for t in bench_jobs.suite_tasks(version=0)]
    assert bm.main(["--out", "unused", "--no-suite", "--list-tasks"]) == 0
    assert capsys.readouterr().out.split() == [t.name for t in bench_jobs.default_tasks()]


def test_the_answer_compares_learned_runs_with_the_best_classical_of_each_kind():
    """P(learned > best observation-only / privileged) per task, and the verdict from its CI."""
    def score(metrics, references):
        return float(metrics["regular_fraction"])

    def task(name):
        return bench_jobs.Task(name, agent_envs.DEFAULT_ENV_ID, {}, agent_envs.DEFAULT_ENV_ID, {},
                               normalize=score, controllers=("no-control", "ogy-delay", "lqr"))

    fractions = {  # per task: agent -> the regular fraction of its 5 runs
        "wins": {"ppo": [1.0] * 5, "no-control": [0.0] * 5, "ogy-delay": [0.1] * 5, "lqr": [1.0] * 5},
        "loses": {"ppo": [0.0] * 5, "no-control": [0.0] * 5, "ogy-delay": [0.9] * 5, "lqr": [1.0] * 5},
        "nothing": {"ppo": [0.0] * 5, "no-control": [0.0] * 5, "ogy-delay": [0.0] * 5, "lqr": [1.0] * 5},
    }
    records = [{"task": t, "agent": a, "run": r, "metrics": {"regular_fraction": x}, "train": None}
               for t, by in fractions.items() for a, xs in by.items() for r, x in enumerate(xs)]
    res = report.aggregate_results([task(t) for t in fractions], records, seeds=5, budgets={}, reps=200)
    rows = {r["task"]: r for r in res["answer"]}
    assert {t: r["verdict"] for t, r in rows.items()} == {
        "wins": "learning wins", "loses": "learning loses", "nothing": "neither regularises"}
    assert rows["wins"]["observation"]["name"] == "ogy-delay" and rows["wins"]["privileged"]["name"] == "lqr"
    assert rows["wins"]["observation"]["probability"] == 1.0
    assert rows["wins"]["privileged"]["probability"] == 0.5  # ties count one half
    assert rows["nothing"]["observation"]["name"] == "no-control"  # the first of a tie at 0
    assert res["best_classical"][report.BEST_OBSERVATION] == ["ogy-delay", "ogy-delay", "no-control"]
    poi = res["probability_of_improvement"][f"ppo,{report.BEST_OBSERVATION}"]
    assert poi["ci"][0] <= poi["probability"] <= poi["ci"][1]
