#!/usr/bin/env bash
# Checks that the dependency list in docs/ARCHITECTURE.md (the ```text block
# after "## Dependencies") is exactly the workspace's crate-to-crate edges
# as the Cargo.toml files declare them (`cargo metadata`, normal dependencies),
# and that no crate's modules import each other in a circle (what the map
# promises: each module's job rests on the ones below it).
set -euo pipefail
cd "$(dirname "$0")/.."
documented=$(awk '/^## Dependencies/{d=1} d&&/^```text/{t=1;next} t&&/^```/{exit} t' docs/ARCHITECTURE.md | sed 's/  */ /g')
actual=$(cargo metadata --format-version 1 --no-deps --offline | python3 -c '
import json, sys
m = json.load(sys.stdin)
for p in m["packages"]:
    deps = sorted(d["name"] for d in p["dependencies"] if d["name"].startswith("feint") and d["kind"] is None)
    print(p["name"], "->", ", ".join(deps))
' | sed 's/ *$//')
if diff <(echo "$documented" | sed 's/ *$//' | sort) <(echo "$actual" | sort); then
    echo "docs/ARCHITECTURE.md: the dependency list matches the Cargo.toml files"
else
    echo "docs/ARCHITECTURE.md's dependency list differs from the Cargo.toml files (< documented, > actual)" >&2
    exit 1
fi

# Module circles: a module's `crate::m` paths in code (not comments, not its tests).
python3 - <<'PY'
import re, sys
from pathlib import Path
circles = []
for src in sorted(Path("crates").glob("*/src")):
    mods = {p.stem: p for p in src.glob("*.rs") if p.stem not in ("lib", "main")}
    uses = {}
    for name, path in mods.items():
        code = path.read_text().split("#[cfg(test)]")[0]
        code = "\n".join(line for line in code.splitlines() if not line.lstrip().startswith("//"))
        refs = set(re.findall(r"\bcrate::([a-z_0-9]+)", code))
        for group in re.findall(r"use crate::\{([^;]*)\};", code, re.S):
            refs |= set(re.findall(r"(?:^|[,{\s])([a-z_0-9]+)::", group))
        uses[name] = sorted(r for r in refs if r in mods and r != name)
    state = {}
    def visit(m, path):
        state[m] = "open"
        for n in uses[m]:
            if state.get(n) == "open":
                circles.append(f"{src.parent.name}: " + " -> ".join(path[path.index(n):] + [n]))
            elif n not in state:
                visit(n, path + [n])
        state[m] = "done"
    for m in sorted(uses):
        if m not in state:
            visit(m, [m])
if circles:
    sys.exit("modules that import each other in a circle:\n  " + "\n  ".join(circles))
print("no crate's modules import each other in a circle")
PY

# Every source file the map names exists (a map that names a moved file is stale).
python3 - <<'PY'
import re, sys
from pathlib import Path
text = Path("docs/ARCHITECTURE.md").read_text()
names = sorted(set(re.findall(r"`(?:[\w/.-]*/)?([\w-]+\.(?:rs|py|sh))`", text)))
files = {p.name for p in Path(".").rglob("*") if p.suffix in (".rs", ".py", ".sh") and not {"target", ".deps", ".git", "runs"} & set(p.parts)}
gone = [n for n in names if n not in files]
if gone:
    sys.exit("docs/ARCHITECTURE.md names files that do not exist: " + ", ".join(gone))
print(f"docs/ARCHITECTURE.md: the {len(names)} source files it names exist")
PY
