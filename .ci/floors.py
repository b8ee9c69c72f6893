"""Print pyproject.toml's lower bounds as pip constraints, ``name==floor``, one a line.

``python .ci/floors.py EXTRA...`` reads the core dependencies and the named extras, and
the extras those name (``gear-env[train]``). .ci/run's lowest line installs with these
constraints, so every ``>=`` in pyproject.toml is a version that CI runs; what they pull
in resolves as usual (the newest that fits, as uv's ``--resolution lowest-direct``).
Standard library only: it runs in a fresh venv, before anything is installed.
"""

import re
import sys
from pathlib import Path

import tomllib

project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
extras, todo, seen = project["optional-dependencies"], list(sys.argv[1:]), set()
reqs = list(project["dependencies"])
while todo:
    extra = todo.pop()
    if extra in seen:
        continue
    seen.add(extra)
    for req in extras[extra]:
        name, spec = re.fullmatch(r"\s*([A-Za-z0-9_.-]+)\s*(\[[^\]]*\])?\s*(.*)", req).group(1, 2)
        if name == project["name"]:
            todo += re.findall(r"[A-Za-z0-9_-]+", spec)
        else:
            reqs.append(req)
floors = {}
for req in reqs:
    name, spec = re.fullmatch(r"\s*([A-Za-z0-9_.-]+)\s*(?:\[[^\]]*\])?\s*(.*)", req).groups()
    floor = re.search(r">=\s*([0-9][^,;\s]*)", spec)
    if floor:
        floors[name.lower()] = floor.group(1)
print("\n".join(f"{n}=={v}" for n, v in sorted(floors.items())))
