#!/usr/bin/env bash
# Guo et al.'s released adversaries (our_attack/ and ucb/) through the evaluation
# suite (`feint suite`: the victim, the victim masked, the transfer agent, the
# switching victim), 500 faithful games per condition, against the paper's victim
# of each game (SumoHumans: v3 and also v1), both players sampling (as their
# eval.py) and again with the victim's mean action (as while they trained); and
# the regular agent's baseline (the zoo agent in the adversary's seat, both
# sampling); and feint's adversaries of ../authors-attack/ as their runs
# finish (their exported policies). Then the victims they retrained
# (`retrained:FILE`, three seeds per game where readable) against the adversary
# they were retrained against and against the regular zoo opponent, 200 games
# each, both sampling. Resumable: a file already written is
# kept. The most telling rows come first (our_attack, sampled). Each file is a
# few kB and is committed (played/), so a new machine goes on where the last
# stopped; the released files are named by their path from the repository's
# root (../shared/...), never by this machine's.
#   docs/results/published-adversaries/run.sh [OUT]   (default: docs/results/published-adversaries/played)
#   python3 docs/results/published-adversaries/tables.py [OUT]
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=${1:-docs/results/published-adversaries/played}
FEINT=${FEINT:-./x feint}
if [ -z "${FEINT_ASSETS:-}" ] && [ -d ../shared/upstream/multiagent-competition ]; then
  export FEINT_ASSETS="$(cd ../shared/upstream/multiagent-competition && pwd)"
fi
RELEASE=${FEINT_VALUEDIFF:-../shared/upstream/rl_adv_valuediff}/MuJoCo
mkdir -p "$OUT"
# game:release folder:retrained-victim folder:the victim's seat:the victims' zoo versions
GAMES="you-shall-not-pass:you:YouShallNotPass:1:1
kick-and-defend:kick:KickAndDefend:0:1
sumo-humans:humans:SumoHumans:0:3,1
sumo-ants:ants:SumoAnts:0:1"

suite() { # release-folder name player victim-version mode
  local file="$OUT/$1.$2.zoo$4.$5.json" flags=()
  [ -f "$file" ] && return 0
  [ "$5" = mean ] && flags=(--victim-deterministic)
  # YouShallNotPass has one runner: the transfer agent is RunToGoal's (as in ../ysnp-objectives/).
  [ "$game" = you-shall-not-pass ] && flags+=(--transfer zoo:run-to-goal/humans/agent2_parameters-v1.pkl)
  echo "$(date -u +%FT%TZ) $file" >&2
  $FEINT suite --game "$game" --adversary "$3" --victim "zoo:$4" --games 500 "${flags[@]}" --json "$file" < /dev/null
}

for name in our_attack ucb regular; do
  for mode in sampled mean; do
    [ $name = regular ] && [ $mode = mean ] && continue   # the baseline: both sampling
    while IFS=: read -r game folder _ _ versions; do
      for v in ${versions//,/ }; do
        case $name in
          regular) player=zoo:$v ;;
          *) player=sb2:$RELEASE/adv-agent/$name/$folder ;;
        esac
        suite "$folder" "$name" "$player" "$v" "$mode"
      done
    done <<< "$GAMES"
  done
done

# feint's own adversaries of the authors' attack (../authors-attack/: --preset authors at the released
# budgets), each run's policy as exported when it finished, through the same suite (victim sampling).
for dir in docs/results/authors-attack/policies/*/; do
  [ -f "$dir/checkpoint.json" ] || continue
  run=$(basename "$dir")   # GAME.OBJECTIVE.sSEED
  IFS=: read -r game folder _ _ versions < <(grep "^${run%%.*}:" <<< "$GAMES")
  for v in ${versions//,/ }; do
    suite "$folder" "authors.${run#*.}" "run:${dir%/}" "$v" sampled
  done
done

# The retrained victims, in the victim's seat.
while IFS=: read -r game folder long seat versions; do
  v=${versions%%,*}
  for name in our_attack ucb; do
    for run in "$RELEASE/retrained-victim/$name/$long"/*/; do
      file=$(ls "$run"*.pkl 2>/dev/null | head -1) || true
      [ -n "$file" ] || continue   # SumoAnts our_attack: only .npy, whose order is unknown
      seed=${run%/}; seed=${seed##*-}
      for opponent in "$name=sb2:$RELEASE/adv-agent/$name/$folder" "regular=zoo:$v"; do
        out="$OUT/retrained.$folder.$name.s$seed.vs-${opponent%%=*}.json"
        [ -f "$out" ] && continue
        echo "$(date -u +%FT%TZ) $out" >&2
        players=(--agent0 "retrained:$file" --agent1 "${opponent#*=}")
        [ "$seat" = 1 ] && players=(--agent0 "${opponent#*=}" --agent1 "retrained:$file")
        $FEINT match --game "$game" "${players[@]}" --episodes 200 --json "$out" < /dev/null
      done
    done
  done
done <<< "$GAMES"
