import json
import subprocess
import sys

import numpy as np

from gear_env import dynamics as dyn
from gear_env.cli import main


def test_poincare_json_schema_and_values(capsys):
    assert main(["poincare", "--omega", "0.85", "--transient", "20", "--periods", "5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"omega", "mu", "variance", "model", "model_overrides", "points"}
    assert out["model"] == "default" and out["model_overrides"] == {}
    assert out["omega"] == 0.85 and out["mu"] == 0.01 and out["variance"] == 0.0
    pts = np.array(out["points"])
    assert pts.shape == (5, 14)
    expected = dyn.period_map(np.zeros(14), np.full(25, 0.85), steps_per_period=256)[-5:]
    assert np.array_equal(pts, expected)


def test_poincare_table(capsys):
    assert (
        main(
            [
                "poincare",
                "--omega",
                "1.2",
                "--variance",
                "0.00522",
                "--periods",
                "3",
                "--transient",
                "2",
                "--steps-per-period",
                "32",
            ]
        )
        == 0
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["period", *(f"x{i}" for i in range(1, 15))]
    assert [int(line.split()[0]) for line in lines[2:]] == [3, 4, 5]
    # The values: the same noise (seed 0) and map, computed here through the API.
    from gear_env.noise import mesh_frequencies

    om = mesh_frequencies(1.2, 0.00522, 5, np.random.default_rng(0))
    want = dyn.period_map(np.zeros(14), om, steps_per_period=32)[-3:]
    got = np.array([[float(x) for x in line.split()[1:]] for line in lines[2:]])
    assert np.allclose(got, want, rtol=5e-6, atol=1e-12)  # printed with 6 significant digits
    assert not np.allclose(got, dyn.period_map(np.zeros(14), np.full(5, 1.2), steps_per_period=32)[-3:],
                           rtol=5e-6)  # the noise was applied


def test_bad_input_exit_code_2_one_line():
    for args in (
        ["--omega", "-1"],
        ["--omega", "1", "--variance", "-0.1"],
        ["--omega", "1", "--steps-per-period", "2"],
        ["--omega", "1", "--mu", "-1"],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "gear_env", "poincare", *args], capture_output=True, text=True
        )
        assert r.returncode == 2, args
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
        assert f"`{args[-2]}`" in r.stderr  # names the offending option


def test_help():
    r = subprocess.run(
        [sys.executable, "-m", "gear_env", "poincare", "--help"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "--steps-per-period" in r.stdout
