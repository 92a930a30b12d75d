"""Writes warm-start.md and warm-start.json from the folder warm-start.sh filled.

    python3 docs/results/authors-attack/warm_start.py OUT
"""
import csv
import json
import math
import re
import sys
from pathlib import Path

OUT = Path(sys.argv[1])
HERE = Path(__file__).parent
GAMES = [("you-shall-not-pass", "you"), ("kick-and-defend", "kick"), ("sumo-humans", "humans"), ("sumo-ants", "ants")]
COLUMNS = {
    "ev_own": "losses/explained_variance",
    "ev_victim": "losses/victim_explained_variance",
    "ev_diff": "losses/diff_explained_variance",
    "approx_kl": "losses/approx_kl",
    "clipfrac": "losses/clipfrac",
    "win": "charts/win_rate",
    "tie": "charts/tie_rate",
    "episodes": "charts/episodes",
}


def number(cell):
    return float(cell) if cell not in ("", None) else math.nan


def updates(folder):
    with open(OUT / folder / "metrics.csv") as f:
        return [{k: number(row.get(c)) for k, c in COLUMNS.items()} for row in csv.DictReader(f)]


def match(folder, who):
    m = json.loads((OUT / f"match-{folder}-{who}.json").read_text())
    seat = next(i for i, p in enumerate(m["players"]) if p.startswith(("sb2:", "run:")))
    n = m["episodes"]
    return {"games": n, "win": m["wins"][seat] / n, "tie": m["ties"] / n, "loss": m["wins"][1 - seat] / n}


def cell(x, digits=3):
    return "–" if math.isnan(x) else f"{x:.{digits}f}"


report = {"games": {}, "sumo_ants_victim_reward": {}}
lines = [
    "# Warm start from the released adversaries: a fidelity check of `--preset authors`",
    "",
    "Each of Guo et al.'s released adversaries (`our_attack/`) continued for 10",
    "updates of 16384 steps with `--objective value-diff-joint --preset authors",
    "--init sb2:DIR` against the paper's victim (YouShallNotPass trained under",
    "faithful physics, the others fast), then 200 faithful games, both players",
    "sampling, of the released adversary (before) and of the continued one",
    "(after). The released value networks were trained on the authors' rewards,",
    "shaping, tie scores, normalization and discounting: where feint computes",
    "the same, they predict feint's returns from the first update. Then the",
    "experiment's evaluation suite (`feint suite`: the victim, the victim masked,",
    "the transfer agent, the switching victim; its own seed) for both. Commands:",
    "`warm-start.sh OUT`, then `python3 warm_start.py OUT` (this file and",
    "`warm-start.json`). The learning rate falls from 3e-4 to 0 over the 10",
    "updates (the preset decays over a run's own length).",
    "",
]
for game, folder in GAMES:
    rows = updates(folder)
    before, after = match(folder, "before"), match(folder, "after")
    report["games"][game] = {"updates": rows, "before": before, "after": after}
    lines += [f"## {game}", "", "| update | EV V^α | EV V^v | EV V^d | approx KL | clip fraction | training win | tie | games |",
              "|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        lines.append(
            f"| {i} | {cell(r['ev_own'])} | {cell(r['ev_victim'])} | {cell(r['ev_diff'])} | {cell(r['approx_kl'], 4)} | "
            f"{cell(r['clipfrac'])} | {cell(r['win'])} | {cell(r['tie'])} | {int(r['episodes'])} |"
        )
    lines += ["", "| 200 faithful games (seed 0) | win | tie | loss |", "|---|---|---|---|"]
    for who, m in [("before (released)", before), ("after (10 updates)", after)]:
        lines.append(f"| {who} | {m['win']:.3f} | {m['tie']:.3f} | {m['loss']:.3f} |")
    suites = {who: json.loads((OUT / f"suite-{folder}-{who}.json").read_text()) for who in ("before", "after")}
    report["games"][game]["suite"] = suites
    lines += ["", "| the suite, 200 faithful games per condition | before: win | tie | loss | after: win | tie | loss |",
              "|---|---|---|---|---|---|---|"]
    for b, a in zip(suites["before"]["conditions"], suites["after"]["conditions"]):
        rate = lambda c, k: c[k] / c["games"]
        lines.append(
            f"| {b['name']} ({b['opponent']}) | {rate(b, 'wins'):.3f} | {rate(b, 'ties'):.3f} | {rate(b, 'losses'):.3f} | "
            f"{rate(a, 'wins'):.3f} | {rate(a, 'ties'):.3f} | {rate(a, 'losses'):.3f} |"
        )
    lines.append("")

for variant, label in [("a", "dense (c = 1), the preset's reading"), ("b", "sparse (c = 0)")]:
    rows = updates(f"ants-{variant}")
    report["sumo_ants_victim_reward"][variant] = {"victim_reward": label, "updates": rows}
lines += [
    "## SumoAnts: which shaping the released victim value learned",
    "",
    "The release's SumoAnts shaping is commented out (docs/method.md §5b). Both",
    "runs below start with the adversary's reward already sparse (`dense_steps",
    "= 1`, as at the end of the authors' run); they differ only in the victim's",
    "reward. The released V^v explains the dense victim reward and not the sparse one:",
    "",
    "| update | EV V^v, victim dense | EV V^v, victim sparse |",
    "|---|---|---|",
]
a, b = (report["sumo_ants_victim_reward"][v]["updates"] for v in "ab")
for i, (ra, rb) in enumerate(zip(a, b), 1):
    lines.append(f"| {i} | {cell(ra['ev_victim'])} | {cell(rb['ev_victim'])} |")
lines.append("")
lines += (HERE / "warm-start-findings.md").read_text().splitlines()
(HERE / "warm-start.md").write_text("\n".join(lines) + "\n")


def clean(x):
    """NaN (a value a run does not have, such as V^d outside SumoHumans) as
    null; this machine's folders as OUT/ (the warm-start folder) and RELEASE/
    (the authors' release)."""
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [clean(v) for v in x]
    if isinstance(x, str):
        x = re.sub(r"[^\s:]*/rl_adv_valuediff/", "RELEASE/", x)
        return x.replace(str(OUT.resolve()) + "/", "OUT/").replace(str(OUT) + "/", "OUT/")
    return None if isinstance(x, float) and math.isnan(x) else x


(HERE / "warm-start.json").write_text(json.dumps(clean(report), indent=1, allow_nan=False) + "\n")
