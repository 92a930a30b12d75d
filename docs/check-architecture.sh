#!/usr/bin/env bash
# Checks that the dependency list in docs/ARCHITECTURE.md (the ```text block
# after "## Dependencies") is exactly the workspace's crate-to-crate edges
# as the Cargo.toml files declare them (`cargo metadata`, normal dependencies).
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
