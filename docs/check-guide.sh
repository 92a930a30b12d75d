#!/usr/bin/env bash
# Runs every ```sh block of docs/guide.md in order, from the repository root,
# in one shell that stops at the first failure: the guide's commands, as
# written. `./x test` runs it.
set -euo pipefail
cd "$(dirname "$0")/.."
# As ./x does: the upstream data beside the checkout when it is there (CI).
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi
script=$(awk '/^```sh$/ {on=1; next} /^```$/ {on=0} on' docs/guide.md)
[ -n "$script" ] || { echo "error: docs/guide.md has no sh blocks" >&2; exit 1; }
echo "running the guide's $(grep -c '^```sh$' docs/guide.md) command blocks" >&2
bash -euo pipefail -c "$script"
echo "the guide's commands all ran" >&2
