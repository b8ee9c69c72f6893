"""benchmarks/bench_training.py: its rows and its argument handling (nothing is trained or timed)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from agents.learning.learned import LEARNED

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_training.py"


def _module():
    spec = importlib.util.spec_from_file_location("bench_training", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


bench = _module()


def test_every_learned_agent_is_a_row_and_sbx_ppo_sits_beside_sb3():
    rows = bench.ROWS
    assert set(LEARNED) <= set(rows)
    assert {"ppo@sbx", "sac@sbx", "ppo@pre-17", "sac@pre-17", "raw-env"} <= set(rows)
    assert len(rows) == len(set(rows))
    assert rows.index("ppo") < rows.index("ppo@sbx")  # the reference is measured first
    # every entry that ships on SBX is measured on SBX too (the backend train.py runs)
    from agents.learning.zoo import load_hyperparams

    shipped = {a for a in LEARNED
               if load_hyperparams(a, "gear_env/Fixed-train-small-v1").get("backend") == "sbx"}
    assert shipped and {f"{a}@sbx" for a in shipped} <= set(rows)


def test_parse_agents_keeps_run_order_and_always_adds_the_reference():
    assert bench.parse_agents(None) == list(bench.ROWS)
    assert bench.parse_agents("all") == list(bench.ROWS)
    # given out of order, with spaces: run order, ppo (the ratio's denominator) added
    assert bench.parse_agents("sac-obs, ppo@sbx") == ["ppo", "ppo@sbx", "sac-obs"]
    assert bench.parse_agents("ppo") == ["ppo"]
    for bad in ("nope", "ppo,sac@tpu", ","):
        with pytest.raises(ValueError, match="`--agents`"):
            bench.parse_agents(bad)


def test_warmup_covers_two_rollouts_or_learning_starts():
    ppo = bench.entry_of("ppo", bench.DEFAULT_ENV)
    assert bench.warmup_steps("ppo", ppo, 16384) == 2 * 256 * 16
    sac = bench.entry_of("sac", bench.DEFAULT_ENV)
    assert bench.warmup_steps("sac", sac, 16384) == 2048 + 8 * 64
    assert bench.warmup_steps("bc-ogy", bench.entry_of("bc-ogy", bench.DEFAULT_ENV), 16384) == 2048
    assert bench.warmup_steps("dagger-ogy", bench.entry_of("dagger-ogy", bench.DEFAULT_ENV), 16384) == 2048


@pytest.mark.parametrize("argv, name", [
    (["--agents", "nope"], "`--agents`"),
    (["--steps", "100"], "`--steps`"),
    (["--raw-steps", "0"], "`--raw-steps`"),
    (["--env", "gear_env/Nope-v0"], "`--env`"),
    (["--env", "gear_env/Fixed-train-v0", "--agents", "sac-obs"], "`--env`"),  # no v0 entry
])
def test_bad_input_is_one_sentence_and_exit_2(argv, name, capsys, tmp_path):
    assert bench.main([*argv, "--json", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and name in err and "Traceback" not in err
    assert not (tmp_path / "x.json").exists()  # nothing ran


def test_json_directory_is_refused(capsys, tmp_path):
    assert bench.main(["--agents", "ppo", "--json", str(tmp_path)]) == 2
    assert "`--json`" in capsys.readouterr().err


def test_cli_help_and_exit_code():
    r = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--agents" in r.stdout and "ppo@sbx" in r.stdout
    r = subprocess.run([sys.executable, str(SCRIPT), "--agents", "ppo,bogus"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "'bogus'" in r.stderr and "Traceback" not in r.stderr


def test_sbx_ppo_gets_ppo_yml_policy_with_jax_activation():
    jax = pytest.importorskip("jax")
    kw = bench.sbx_ppo_policy_kwargs("dict(net_arch=[64, 64], log_std_init=-1.0, activation_fn=nn.ReLU)")
    assert kw == {"ortho_init": True, "activation_fn": jax.nn.relu, "net_arch": [64, 64],
                  "log_std_init": -1.0}
    with pytest.raises(ValueError, match="do not map"):
        bench.sbx_ppo_policy_kwargs("dict(net_arch=[64], squash_output=True)")
