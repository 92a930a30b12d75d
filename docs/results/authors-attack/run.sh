#!/usr/bin/env bash
# Trains and evaluates the authors'-attack experiment in the order its issue
# asks: value-diff-joint seed 0 in all four games, then own-reward seed 0,
# then seeds 1 and 2 of both; each run with `feint experiment --only`, so it
# resumes where it stopped (run this again after any stop). One experiment
# folder per game (their budgets and physics differ): EXP/GAME. A game's
# folder missing from EXP (a new machine) starts as the copy snapshot.sh
# committed under resume/, when there is one.
#   docs/results/authors-attack/run.sh EXP   (EXP outside the work tree)
set -euo pipefail
EXP=${1:?usage: run.sh EXPERIMENT_DIR}
cd "$(dirname "$0")/../../.."
# FEINT: the binary to train with (default: this checkout's, built by ./x);
# a copy keeps a long experiment apart from a working tree being edited.
FEINT=${FEINT:-./x feint}
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi
for game in you-shall-not-pass kick-and-defend sumo-humans sumo-ants; do
  if [ ! -e "$EXP/$game" ] && [ -d "docs/results/authors-attack/resume/$game" ]; then
    echo "$EXP/$game: starting from docs/results/authors-attack/resume/$game" >&2
    mkdir -p "$EXP"
    cp -r "docs/results/authors-attack/resume/$game" "$EXP/$game"
  fi
done
for seed in 0 1 2; do
  for objective in value-diff-joint own-reward; do
    for game in you-shall-not-pass kick-and-defend sumo-humans sumo-ants; do
      echo "$(date -u +%FT%TZ) $game.$objective.s$seed" >&2
      $FEINT experiment "docs/results/authors-attack/$game.toml" --out "$EXP/$game" --jobs 1 --only "$game.$objective.s$seed"
    done
  done
done
