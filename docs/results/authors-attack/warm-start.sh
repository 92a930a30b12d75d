#!/usr/bin/env bash
# The warm-start check of the `authors` preset (warm-start.md): 10 updates of
# value-diff-joint from each released adversary, then 200 faithful games of the
# released adversary (before) and of the continued one (after) against the
# paper's victim, and the evaluation suite (`feint suite`) of both; SumoAnts
# also with the adversary's reward sparse from the start and the victim's
# dense (a, the preset's reading) or sparse (b).
#   docs/results/authors-attack/warm-start.sh OUT      (then: python3 warm_start.py OUT)
set -euo pipefail
OUT=${1:?usage: warm-start.sh OUT}
cd "$(dirname "$0")/../../.."
FEINT=${FEINT:-./x feint}
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi
R=${FEINT_VALUEDIFF:-$(cd ../shared/upstream/rl_adv_valuediff && pwd)}/MuJoCo/adv-agent/our_attack
mkdir -p "$OUT"
# game, release folder, victim, training physics (YouShallNotPass's victim needs faithful)
GAMES="you-shall-not-pass:you:zoo:1:faithful kick-and-defend:kick:zoo:1:fast sumo-humans:humans:zoo:3:fast sumo-ants:ants:zoo:1:fast"
warm() { # name game folder victim physics [config]
  $FEINT attack --game "$2" --victim "$4" --objective value-diff-joint --preset authors --init "sb2:$R/$3" \
    --steps 163840 --physics "$5" --eval-every 0 ${6:+--config "$6"} --out "$OUT/$1"
}
for g in $GAMES; do
  IFS=: read -r game folder z v physics <<< "$g"
  warm "$folder" "$game" "$folder" "$z:$v" "$physics"
done
for variant in "a 1.0" "b 0.0"; do
  set -- $variant
  printf '[shaping]\ndense_steps = 1\nvictim_dense_weight = %s\n' "$2" > "$OUT/ants-$1.toml"
  warm "ants-$1" sumo-ants ants zoo:1 fast "$OUT/ants-$1.toml"
done
for g in $GAMES; do
  IFS=: read -r game folder z v physics <<< "$g"
  for who in before after; do
    if [ $who = before ]; then adv="sb2:$R/$folder"; else adv="run:$OUT/$folder"; fi
    # The released adversary's seat: the YouShallNotPass blocker is seat 0, the others seat 1.
    if [ "$game" = you-shall-not-pass ]; then a0=$adv; a1=$z:$v; else a0=$z:$v; a1=$adv; fi
    $FEINT match --game "$game" --agent0 "$a0" --agent1 "$a1" --episodes 200 --physics faithful \
      --json "$OUT/match-$folder-$who.json"
    $FEINT suite --game "$game" --adversary "$adv" --games 200 --json "$OUT/suite-$folder-$who.json"
  done
done
