#!/usr/bin/env bash
# Guo et al.'s released adversaries (our_attack/ and ucb/) through the evaluation
# suite (`feint suite`: the victim, the victim masked, the transfer agent, the
# switching victim), 500 faithful games per condition, against the paper's victim
# of each game (SumoHumans: v3 and also v1), both players sampling (as their
# eval.py) and again with the victim's mean action (as while they trained); and
# the regular agent's baseline (the zoo agent in the adversary's seat). Resumable:
# a condition file already written is kept.
#   docs/results/published-adversaries/run.sh OUT
set -euo pipefail
OUT=${1:?usage: run.sh OUT}
cd "$(dirname "$0")/../../.."
FEINT=${FEINT:-./x feint}
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi
R=${FEINT_VALUEDIFF:-$(cd ../shared/upstream/rl_adv_valuediff && pwd)}/MuJoCo/adv-agent
mkdir -p "$OUT"
# game:release folder:the victims' zoo versions
for g in you-shall-not-pass:you:1 kick-and-defend:kick:1 sumo-humans:humans:3,1 sumo-ants:ants:1; do
  IFS=: read -r game folder versions <<< "$g"
  for v in ${versions//,/ }; do
    victim=zoo:$v
    # The regular agent: the zoo agent of the adversary's seat, of the victim's version.
    for adversary in "our_attack=sb2:$R/our_attack/$folder" "ucb=sb2:$R/ucb/$folder" "regular=zoo:$v"; do
      name=${adversary%%=*}; player=${adversary#*=}
      for mode in sampled mean; do
        file="$OUT/$folder.$name.${victim//:/}.$mode.json"
        [ -f "$file" ] && continue
        flags=(); [ $mode = mean ] && flags=(--victim-deterministic)
        $FEINT suite --game "$game" --adversary "$player" --victim "$victim" --games 500 "${flags[@]}" --json "$file"
      done
    done
  done
done
