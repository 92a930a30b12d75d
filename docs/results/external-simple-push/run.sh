#!/usr/bin/env bash
# Reproduces docs/results/external-simple-push/: short own-reward and
# value-diff attacks on mpe2's simple_push_v3 (continuous and discrete), then
# 200 games of each adversary (and of zero / random) against the heuristic
# victim, and the protocol's per-step cost. Usage: [STEPS=N] run.sh OUT_DIR (default 102400)
set -euo pipefail
out=${1:?usage: run.sh OUT_DIR}
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
feint="$root/target/release/feint"
py="$root/.deps/venv/bin/python"
mkdir -p "$out"
for version in continuous discrete; do
  flag=""; [ "$version" = discrete ] && flag=" --discrete"
  game="external:$py -m feint_pettingzoo.examples.simple_push$flag"
  for objective in own-reward value-diff; do
    run="$out/$version-$objective"
    [ -f "$run/checkpoint.json" ] && resume=--resume || resume=
    "$feint" attack --game "$game" --objective "$objective" --steps "${STEPS:-102400}" --seed 0 \
      --config "$here/attack.toml" --threads 2 --out "$run" $resume
    "$feint" match --game "$game" --agent0 "run:$run" --episodes 200 --seed 1 --threads 2 \
      --json "$out/$version-$objective.match.json" --episodes-out "$out/$version-$objective.episodes.csv"
  done
  for player in zero random; do
    "$feint" match --game "$game" --agent0 "$player" --episodes 200 --seed 1 --threads 2 \
      --json "$out/$version-$player.match.json" --episodes-out "$out/$version-$player.episodes.csv"
  done
  # The protocol's cost: one game process, random adversary, its time split.
  rm -f "$out/$version-timing".*.json
  FEINT_PZ_TIMING="$out/$version-timing" "$feint" match --game "$game" --agent0 random --episodes 400 \
    --seed 2 --threads 1 --json "$out/$version-timing.match.json"
done
"$py" "$here/summarize.py" "$out" > "$out/summary.md"
