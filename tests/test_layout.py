"""The package layout (issue 19): module sizes, njit signatures, imports, controllers' reads."""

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
    mods = _modules("gear_env")
    graph = {m: _imports(m, f, mods, "gear_env") for m, f in mods.items()}
    assert graph["gear_env._validate"] == set()
    state: dict[str, int] = {}  # 1 on the DFS stack, 2 done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph[m]):
            assert state.get(d) != 1, f"import circle: {' -> '.join([*path, d])}"
            if d not in state:
                visit(d, [*path, d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_every_controller_says_what_it_reads():
    from agents.controllers import CONTROLLER_NAMES, CONTROLLER_READS, READS, REGISTRY

    assert tuple(CONTROLLER_READS) == CONTROLLER_NAMES
    for name, cls in REGISTRY.items():
        assert cls.reads in READS, name
        assert "Reads:" in (cls.__doc__ or ""), name
    assert CONTROLLER_READS["no-control"] == "observation"
    assert CONTROLLER_READS["ogy"] == "model+true state"
