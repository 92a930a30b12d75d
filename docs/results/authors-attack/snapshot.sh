#!/usr/bin/env bash
# Keeps the experiment across machines. A session's machine can be gone by
# the next session (twice so far, taking up to 11.5M trained steps with it),
# and a seed of this experiment needs many sessions, so each session ends by
# copying what a resume needs into resume/ (committed; a few MB: each run's
# checkpoint with its optimizer state, metrics, config and suite, and each
# folder's experiment.json and baselines), replacing the last session's copy.
# run.sh starts from resume/ when its experiment folder is missing. resume/
# is removed once every run has finished and its policy is in policies/.
# It also exports each finished run's policy (`feint export`: the network and
# its observation filter, no optimizer state) into policies/RUN, once.
#   FEINT=BINARY docs/results/authors-attack/snapshot.sh EXP
set -euo pipefail
EXP=$(realpath "${1:?usage: snapshot.sh EXPERIMENT_DIR}")
cd "$(dirname "$0")"
[ -d "$EXP" ] || { echo "error: no experiment folder $EXP" >&2; exit 1; }
FEINT=${FEINT:-../../../x feint}
for run in "$EXP"/*/runs/*/; do
  name=$(basename "$run")
  if [ -f "$run/suite.json" ] && [ ! -f "policies/$name/checkpoint.json" ]; then
    $FEINT export "$run" --out "$PWD/policies/$name"
  fi
done
# The writer pauses while its files are copied, so checkpoint and metrics agree.
pids=$(pgrep -f "feint experiment docs/results/authors-attack/" || true)
[ -z "$pids" ] || kill -STOP $pids
trap '[ -z "$pids" ] || kill -CONT $pids' EXIT
rm -rf resume.partial
for dir in "$EXP"/*/; do
  to="$PWD/resume.partial/$(basename "$dir")"
  mkdir -p "$to"
  # Unfinished writes (*.partial, .staging) and the folder's lock stay behind.
  (cd "$dir" && find . -type f ! -name '*.partial' ! -path '*.staging*' ! -name .feint.lock -print0 |
    xargs -0 -r cp --parents -t "$to")
done
rm -rf resume && mv resume.partial resume
du -sh resume
