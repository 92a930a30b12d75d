#!/usr/bin/env bash
# Checks that a change to the training code left every bit of training as it
# was: five short seeded runs (an attack on an MLP victim, an attack on an LSTM
# victim with the reward-difference term, a retraining of an MLP and of an LSTM
# victim, a retraining against a weighted mix of opponents), each with two
# feint binaries (say, one built before the change and one after), and their
# checkpoint tensors compared byte for byte.
#   docs/check-same-bits.sh OLD_FEINT NEW_FEINT [WORK_DIR]
set -euo pipefail
OLD=${1:?usage: check-same-bits.sh OLD_FEINT NEW_FEINT [WORK_DIR]}
NEW=${2:?usage: check-same-bits.sh OLD_FEINT NEW_FEINT [WORK_DIR]}
cd "$(dirname "$0")/.."
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi
WORK=${3:-$(mktemp -d)}
mkdir -p "$WORK"
# 3 updates of 8 games x 64 steps, 4 minibatches, 2 epochs: a few seconds each.
cat > "$WORK/small.toml" <<'EOF'
eval_every = 0
[ppo]
num_envs = 8
num_steps = 64
num_minibatches = 4
update_epochs = 2
EOF
common=(--steps 1536 --physics fast --config "$WORK/small.toml" --seed 7)
runs=(
  "attack-mlp|attack --game you-shall-not-pass --victim zoo:1 --objective value-diff"
  "attack-lstm|attack --game sumo-humans --victim zoo:3 --objective value-diff-joint --preset authors"
  "retrain-mlp|retrain --game you-shall-not-pass --victim zoo:1 --opponent zoo:1=1 --robustness-games 0"
  "retrain-lstm|retrain --game kick-and-defend --victim zoo:1 --opponent zoo:1=1 --robustness-games 0"
  "retrain-mix|retrain --game you-shall-not-pass --victim zoo:1 --opponent zoo:1=0.7 --opponent zero=0.3 --robustness-games 0"
)
status=0
for run in "${runs[@]}"; do
  name=${run%%|*}; args=${run#*|}
  for which in old new; do
    bin=$OLD; [ $which = new ] && bin=$NEW
    rm -rf "$WORK/$name.$which"
    # shellcheck disable=SC2086
    "$bin" $args "${common[@]}" --out "$WORK/$name.$which" > "$WORK/$name.$which.log" 2>&1 < /dev/null \
      || { echo "$name: $which binary failed (see $WORK/$name.$which.log)" >&2; status=1; continue 2; }
  done
  a=$(ls "$WORK/$name.old"/checkpoint-*.safetensors) b=$(ls "$WORK/$name.new"/checkpoint-*.safetensors)
  if cmp -s "$a" "$b"; then
    echo "$name: identical checkpoint ($(basename "$a"), $(stat -c %s "$a") bytes)"
  else
    echo "$name: the checkpoints differ ($a, $b)" >&2
    status=1
  fi
done
exit $status
