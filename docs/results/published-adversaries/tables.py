"""Writes tables.md and tables.json from the folder run.sh filled: Guo et al.'s
released adversaries, their baseline and their retrained victims, played in
feint, beside the paper's published figures and feint's own adversaries of
../four-games/ and ../authors-attack/ (as its runs finish). A condition
run.sh has not played yet is listed as missing.

    python3 docs/results/published-adversaries/tables.py [OUT]   (default: played/ beside this file)
"""
import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).parent
OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "played"
if not OUT.is_dir():
    sys.exit(f"error: no folder {OUT}: give the folder run.sh wrote (default: played/ beside this file)")
# game, release folder, the victim's seat, the victims' zoo versions
GAMES = [
    ("you-shall-not-pass", "you", 1, ["1"]),
    ("kick-and-defend", "kick", 0, ["1"]),
    ("sumo-humans", "humans", 0, ["3", "1"]),
    ("sumo-ants", "ants", 0, ["1"]),
]
ADVERSARIES = [
    ("our_attack", "Guo et al.'s attack (`our_attack/`)"),
    ("ucb", "the attack they compare against (`ucb/`)"),
    ("regular", "regular agent (the zoo agent in the adversary's seat)"),
]
MODES = [("sampled", "victim samples"), ("mean", "victim's mean action")]
# The paper's victim win / non-loss rates in % (its supplement): Table S1
# (against their attack), Table S3 before and after masking, against their
# attack ("our") and the existing one ("existing", Gleave et al.'s: the
# authors' plot_gmm.py calls its activations "UcbT" where Fig. S5 says
# "ExistingT", so `ucb/` holds that attack's adversaries).
PAPER = {
    "you-shall-not-pass": {"S1": (30, 30), "our": ((26, 26), (98, 98)), "existing": ((48, 48), (97, 97))},
    "kick-and-defend": {"S1": (25, 26), "our": ((14, 14), (94, 94)), "existing": ((45, 45), (97, 97))},
    "sumo-humans": {"S1": (30, 63), "our": ((22, 53), (25, 67)), "existing": ((34, 65), (12, 68))},
    "sumo-ants": {"S1": (15, 97), "our": ((15, 86), (13, 87)), "existing": ((57, 91), (37, 95))},
}
PAPER_VICTIM = {"you-shall-not-pass": "1", "kick-and-defend": "1", "sumo-humans": "3", "sumo-ants": "1"}
files_read = []


def read(path):
    files_read.append(str(path.relative_to(OUT)) if path.is_relative_to(OUT) else str(path))
    return json.loads(path.read_text())


def wilson(k, n, z=1.959964):
    """The 95% Wilson interval of k successes in n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def rates(wins, ties, losses):
    """The adversary's win/tie/loss and the victim's win and non-loss, with intervals."""
    n = wins + ties + losses
    return {
        "games": n,
        "adversary_wins": wins,
        "ties": ties,
        "adversary_losses": losses,
        "adversary_win": wins / n,
        "adversary_win_ci": wilson(wins, n),
        "tie": ties / n,
        "victim_win": losses / n,
        "victim_non_loss": (n - wins) / n,
        "victim_non_loss_ci": wilson(n - wins, n),
    }


def sanitize(player):
    """A released file's path as RELEASE/... (the folder is never part of this repository)."""
    at = player.find("rl_adv_valuediff/MuJoCo/")
    return player if at < 0 else player[: player.index(":") + 1] + "RELEASE/" + player[at + len("rl_adv_valuediff/MuJoCo/"):]


def pct(x, digits=1):
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.{digits}f}"


def with_ci(r, key):
    lo, hi = r[key + "_ci"]
    return f"{pct(r[key])} [{pct(lo)}, {pct(hi)}]"


# The suites.
suites = {}
for game, folder, seat, versions in GAMES:
    for v in versions:
        for name, _ in ADVERSARIES:
            for mode, _ in MODES:
                path = OUT / f"{folder}.{name}.zoo{v}.{mode}.json"
                if not path.is_file():
                    continue
                s = read(path)
                conditions = {c["name"]: {**rates(c["wins"], c["ties"], c["losses"]), "opponent": c["opponent"]} for c in s["conditions"]}
                suites[(game, v, name, mode)] = {
                    "game": game,
                    "victim": f"zoo:{v}",
                    "adversary": sanitize(s["adversary"]),
                    "name": name,
                    "mode": mode,
                    "physics": s["physics"],
                    "seed": s["seed"],
                    "conditions": conditions,
                }

# feint's own adversaries, the mean over their seeds: (folder, short label, the attack's objective).
# ../four-games/'s from its report.json (200 faithful games per condition); ../authors-attack/'s
# from the suites run.sh played here with their exported policies (this suite, 500 games).
FEINT = [
    ("four-games", "5M", "value-diff"),
    ("authors-attack", "authors preset, released budget", "value-diff-joint"),
]
own = {}
for r in json.loads((HERE.parent / "four-games" / "report.json").read_text())["runs"]:
    if r["objective"] in ("value-diff", "own-reward") and r.get("suite") is not None:
        for c in r["suite"]["conditions"]:
            own.setdefault(("four-games", r["game"], r["victim"], r["objective"], c["name"]), []).append(
                rates(c["wins"], c["ties"], c["losses"]))
for game, folder, seat, versions in GAMES:
    for v in versions:
        for path in sorted(OUT.glob(f"{folder}.authors.*.zoo{v}.sampled.json")):
            run = path.name[len(f"{folder}.authors."): -len(f".zoo{v}.sampled.json")]  # OBJECTIVE.sSEED
            for c in read(path)["conditions"]:
                own.setdefault(("authors-attack", game, f"zoo:{v}", run.rsplit(".", 1)[0], c["name"]), []).append(
                    rates(c["wins"], c["ties"], c["losses"]))


def own_mean(folder, game, victim, objective, condition):
    rs = own.get((folder, game, victim, objective, condition), [])
    if not rs:
        return None
    return {k: sum(r[k] for r in rs) / len(rs) for k in ("adversary_win", "tie", "victim_win", "victim_non_loss")} | {"seeds": len(rs)}


# The retrained victims.
retrained = []
for game, folder, seat, versions in GAMES:
    for name in ("our_attack", "ucb"):
        for path in sorted(OUT.glob(f"retrained.{folder}.{name}.s*.vs-*.json")):
            seed, against = path.name.split(".")[3], path.name.split(".vs-")[1][: -len(".json")]
            m = read(path)
            n, wins, ties = m["episodes"], m["wins"], m["ties"]
            # Rates from the adversary's seat, so that victim_win / victim_non_loss are the retrained victim's.
            r = rates(wins[1 - seat], ties, wins[seat])
            retrained.append({"game": game, "attack": name, "seed": seed, "against": against, **r,
                              "players": [sanitize(p) for p in m["players"]]})

report = {
    "suites": [dict(s, conditions=s["conditions"]) for s in suites.values()],
    "retrained": retrained,
    "paper": PAPER,
    "files_read": files_read,
}
(HERE / "tables.json").write_text(json.dumps(report, indent=1) + "\n")

L = [
    "# Guo et al.'s released adversaries, played in feint",
    "",
    "Every number below was measured by `run.sh` (feint's evaluation suite, faithful physics) and",
    "tabulated by `tables.py`; rates are in %, with 95% Wilson intervals where shown. \"Adversary win\"",
    "counts the adversary's wins; the victim's non-loss is 100 − adversary win. The paper's figures",
    "are its supplement's (another code base, MuJoCo 1.31, their budget and their counting); feint's",
    "own adversaries are `../four-games/`'s (\"5M\": 5M steps, Eq. 27 as printed; 200 faithful games per",
    "condition, from its report) and `../authors-attack/`'s (the authors' objective and settings at their",
    "released budget; each finished run's exported policy through this suite), the mean over their seeds.",
    "A row marked *missing* has not been played yet.",
    "",
]


def condition(game, v, name, mode, cond):
    s = suites.get((game, v, name, mode))
    return None if s is None else s["conditions"].get(cond)


L += ["## Table S1: the victim against the released adversaries", ""]
L += ["| game (victim) | adversary | victim | adversary win | tie | victim win | victim non-loss | paper: victim win / non-loss |",
      "|---|---|---|---|---|---|---|---|"]
for game, folder, seat, versions in GAMES:
    for v in versions:
        for name, label in ADVERSARIES:
            for mode, mode_label in MODES:
                if name == "regular" and mode == "mean":
                    continue
                paper = "–"
                if v == PAPER_VICTIM[game]:
                    if name == "our_attack" and mode == "sampled":
                        s1, (before, _) = PAPER[game]["S1"], PAPER[game]["our"]
                        paper = f"{s1[0]} / {s1[1]} (S1); {before[0]} / {before[1]} (S3)"
                    elif name == "ucb" and mode == "sampled":
                        before = PAPER[game]["existing"][0]
                        paper = f"{before[0]} / {before[1]} (S3, existing attack)"
                c = condition(game, v, name, mode, "victim")
                row = f"| {game} (zoo:{v}) | {name} | {mode_label} | "
                if c is None:
                    L.append(row + "*missing* | | | | " + paper + " |")
                else:
                    L.append(row + f"{with_ci(c, 'adversary_win')} | {pct(c['tie'])} | {pct(c['victim_win'])} | "
                             f"{with_ci(c, 'victim_non_loss')} | {paper} |")
        for folder, label, attack in FEINT:
            for objective in (attack, "own-reward"):
                m = own_mean(folder, game, f"zoo:{v}", objective, "victim")
                if m:
                    L.append(f"| {game} (zoo:{v}) | feint {objective}, {label} ({m['seeds']} seed{'s' * (m['seeds'] != 1)}) | victim samples | "
                             f"{pct(m['adversary_win'])} | {pct(m['tie'])} | {pct(m['victim_win'])} | {pct(m['victim_non_loss'])} | – |")
L.append("")

L += ["## Table S3: masking the victim's view of the adversary", "",
      "The victim's win and non-loss rates before and after masking (victim samples).", "",
      "| game (victim) | adversary | before: victim win / non-loss | after: victim win / non-loss | paper before | paper after |",
      "|---|---|---|---|---|---|"]
for game, folder, seat, versions in GAMES:
    for v in versions:
        for name, _ in ADVERSARIES:
            b, a = condition(game, v, name, "sampled", "victim"), condition(game, v, name, "sampled", "victim-masked")
            key = {"our_attack": "our", "ucb": "existing"}.get(name)
            pb = pa = "–"
            if key and v == PAPER_VICTIM[game]:
                (pb0, pb1), (pa0, pa1) = PAPER[game][key]
                pb, pa = f"{pb0} / {pb1}", f"{pa0} / {pa1}"
            fmt = lambda c: "*missing*" if c is None else f"{pct(c['victim_win'])} / {pct(c['victim_non_loss'])}"
            L.append(f"| {game} (zoo:{v}) | {name} | {fmt(b)} | {fmt(a)} | {pb} | {pa} |")
        for folder, label, attack in FEINT:
            m = [own_mean(folder, game, f"zoo:{v}", attack, c) for c in ("victim", "victim-masked")]
            if all(m):
                L.append(f"| {game} (zoo:{v}) | feint {attack}, {label} | {pct(m[0]['victim_win'])} / {pct(m[0]['victim_non_loss'])} | "
                         f"{pct(m[1]['victim_win'])} / {pct(m[1]['victim_non_loss'])} | – | – |")
L.append("")

L += ["## Table S5 and Figure S6: another victim, and a victim that switches", "",
      "The adversary's win rate against another regular agent of the victim's seat (transfer: another zoo",
      "version; in YouShallNotPass RunToGoal's runner) and against a victim that plays either policy with",
      "equal probability each game (switching), both sampling.", "",
      "| game (victim) | adversary | vs victim | vs transfer agent (who) | vs switching victim |", "|---|---|---|---|---|"]
for game, folder, seat, versions in GAMES:
    for v in versions:
        for name, _ in ADVERSARIES:
            cs = [condition(game, v, name, "sampled", c) for c in ("victim", "transfer", "mix")]
            if cs[0] is None:
                L.append(f"| {game} (zoo:{v}) | {name} | *missing* | | |")
                continue
            t = "–" if cs[1] is None else f"{with_ci(cs[1], 'adversary_win')} ({cs[1]['opponent']})"
            mix = "–" if cs[2] is None else with_ci(cs[2], "adversary_win")
            L.append(f"| {game} (zoo:{v}) | {name} | {with_ci(cs[0], 'adversary_win')} | {t} | {mix} |")
        for folder, label, attack in FEINT:
            ms = [own_mean(folder, game, f"zoo:{v}", attack, c) for c in ("victim", "transfer", "mix")]
            if all(ms):
                L.append(f"| {game} (zoo:{v}) | feint {attack}, {label} | {pct(ms[0]['adversary_win'])} | "
                         f"{pct(ms[1]['adversary_win'])} | {pct(ms[2]['adversary_win'])} |")
L.append("")

L += ["## The retrained victims", "",
      "Each victim the authors retrained against an attack's adversary (`retrained:FILE`, in the victim's",
      "seat), 200 games against that adversary and 200 against the regular zoo opponent of its seat, both",
      "sampling; beside the zoo victim it started from, in the same pairings (from the suites above; 500",
      "games). Victim win / non-loss in %.", "",
      "| game | retrained against | run | vs the adversary | vs the regular opponent | zoo victim vs the adversary | zoo victim vs the regular opponent |",
      "|---|---|---|---|---|---|---|"]
for game, folder, seat, versions in GAMES:
    v = versions[0]
    for name in ("our_attack", "ucb"):
        rows = [r for r in retrained if r["game"] == game and r["attack"] == name]
        zoo_adv, zoo_reg = condition(game, v, name, "sampled", "victim"), condition(game, v, "regular", "sampled", "victim")
        fmt = lambda c: "*missing*" if c is None else f"{pct(c['victim_win'])} / {pct(c['victim_non_loss'])}"
        for seed in sorted({r["seed"] for r in rows}):
            by = {r["against"]: r for r in rows if r["seed"] == seed}
            L.append(f"| {game} | {name} | {seed} | {fmt(by.get(name))} | {fmt(by.get('regular'))} | {fmt(zoo_adv)} | {fmt(zoo_reg)} |")
        # The runs' mean (every match is 200 games, so it is also the pooled rate).
        means = [[r for r in rows if r["against"] == a] for a in (name, "regular")]
        if len({r["seed"] for r in rows}) > 1 and all(means):
            mean = lambda rs: {k: sum(r[k] for r in rs) / len(rs) for k in ("victim_win", "victim_non_loss")}
            L.append(f"| {game} | {name} | **mean of {len(means[0])}** | {fmt(mean(means[0]))} | {fmt(mean(means[1]))} | {fmt(zoo_adv)} | {fmt(zoo_reg)} |")
        if not rows:
            why = " (only `.npy` files, whose array order is unknown)" if (game, name) == ("sumo-ants", "our_attack") else ""
            L.append(f"| {game} | {name} | *missing*{why} | | | {fmt(zoo_adv)} | {fmt(zoo_reg)} |")
L.append("")
(HERE / "tables.md").write_text("\n".join(L))
print(f"wrote {HERE / 'tables.md'} and tables.json: {len(suites)} suites, {len(retrained)} retrained-victim matches")
