"""The package layout (issues 19, 25): module sizes, njit signatures, imports, layers, controllers' reads."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 700
MAX_NJIT_PARAMS = 12


def _modules(package: str) -> dict[str, Path]:
    out = {}
    for f in (ROOT / package).rglob("*.py"):
        parts = f.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = f
    return out


def _imports(name: str, path: Path, known: dict[str, Path], package: str) -> set[str]:
    """The package modules ``name`` imports anywhere in its file (deferred ones too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] != package:
                continue
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                found.add(full if full in known else node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == package)
    return {m for m in found if m in known and m != name}


def _graph(package: str) -> dict[str, set[str]]:
    mods = _modules(package)
    return {m: _imports(m, f, mods, package) for m, f in mods.items()}


def _circle(graph: dict[str, set[str]]) -> list[str] | None:
    """The first import circle of ``graph`` (a path that ends where it starts), or None."""
    state: dict[str, int] = {}  # 1 on the DFS stack, 2 done

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return [*path[path.index(d):], d]
            if d not in state and (found := visit(d, [*path, d])):
                return found
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m, [m])):
            return found
    return None


def test_no_module_over_700_lines_but_the_kernel():
    long = {}
    for pkg in ("gear_env", "agents"):
        for f in _modules(pkg).values():
            n = len(f.read_text().splitlines())
            if n > MAX_LINES and f.name != "dynamics.py":
                long[str(f.relative_to(ROOT))] = n
    assert long == {}


def test_no_njit_function_takes_more_than_a_dozen_parameters_in_the_env_core():
    wide = {}
    for f in (ROOT / "gear_env" / "envs").glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.FunctionDef) and any(
                    "njit" in ast.unparse(d) for d in node.decorator_list):
                a = node.args
                n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                if n > MAX_NJIT_PARAMS:
                    wide[f"{f.name}:{node.name}"] = n
    assert wide == {}


def test_validate_imports_nothing_of_the_package_and_gear_env_has_no_import_circle():
    graph = _graph("gear_env")
    assert graph["gear_env._validate"] == set()
    circle = _circle(graph)
    assert circle is None, f"import circle: {' -> '.join(circle)}"


def test_agents_has_no_import_circle_deferred_imports_included():
    circle = _circle(_graph("agents"))
    assert circle is None, f"import circle: {' -> '.join(circle)}"


def test_the_circle_finder_finds_the_circles_agents_had_before_issue_25():
    # agents/ before issue 25: a controller tuned itself through the CLI module that
    # imports every controller, and the job grid and the suite reference imported
    # each other (both through deferred imports).
    old = {"agents.controllers": {"agents.controllers.best_constant"},
           "agents.controllers.best_constant": {"agents.evaluate"},
           "agents.evaluate": {"agents.controllers", "agents.envs"}, "agents.envs": set(),
           "agents.jobs": {"agents.suite_reference"}, "agents.suite_reference": {"agents.jobs"}}
    assert _circle(old) == ["agents.controllers", "agents.controllers.best_constant",
                            "agents.evaluate", "agents.controllers"]
    del old["agents.evaluate"]
    old["agents.controllers.best_constant"] = set()
    assert _circle(old) == ["agents.jobs", "agents.suite_reference", "agents.jobs"]
    old["agents.suite_reference"] = set()
    assert _circle(old) is None


def _layer_of(module: str, layers) -> int:
    """The index in ``layers`` of the longest package prefix of ``module``."""
    best, rank = -1, None
    for i, names in enumerate(layers):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, rank = len(name), i
    assert rank is not None, f"{module} is in no layer of agents.LAYERS"
    return rank


def _package_of(module: str, layers) -> str:
    return max((n for names in layers for n in names
                if module == n or module.startswith(n + ".")), key=len)


def test_agents_layers_import_one_way():
    from agents import LAYERS

    graph = _graph("agents")
    wrong = []
    for m, deps in graph.items():
        for d in deps:
            up = _layer_of(d, LAYERS) > _layer_of(m, LAYERS)
            sibling = (_layer_of(d, LAYERS) == _layer_of(m, LAYERS)
                       and _package_of(d, LAYERS) != _package_of(m, LAYERS))
            if up or sibling:
                wrong.append(f"{m} -> {d}")
    assert wrong == []
    # the layers the issue names, in this order
    order = [_layer_of(m, LAYERS) for m in ("agents.envs", "agents.evaluation.judge",
                                            "agents.controllers.best_constant",
                                            "agents.evaluate", "agents.benchmark.driver")]
    assert order == sorted(order) and len(set(order)) == 5
    assert _layer_of("agents.learning.training", LAYERS) == _layer_of("agents.controllers", LAYERS)


def test_every_deferred_import_in_agents_says_why():
    bare = []
    for f in sorted((ROOT / "agents").rglob("*.py")):
        rel = str(f.relative_to(ROOT))
        lines = f.read_text().splitlines()
        for fn in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    first, above = lines[node.lineno - 1], lines[node.lineno - 2].strip()
                    if "#" not in first and not above.startswith("#"):
                        bare.append(f"{rel}:{node.lineno}: {first.strip()}")
    assert bare == []


def test_every_controller_says_what_it_reads():
    from agents.controllers import CONTROLLER_NAMES, CONTROLLER_READS, READS, REGISTRY

    assert tuple(CONTROLLER_READS) == CONTROLLER_NAMES
    for name, cls in REGISTRY.items():
        assert cls.reads in READS, name
        assert "Reads:" in (cls.__doc__ or ""), name
    assert CONTROLLER_READS["no-control"] == "observation"
    assert CONTROLLER_READS["ogy"] == "model+true state"
