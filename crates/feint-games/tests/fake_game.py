"""A tiny game speaking feint's protocol (docs/PROTOCOL.md), standard library
only, for the tests of ProcessGame and of training through it. Seat 0 sees
[target, t / LEN] and is rewarded -|action - target| (continuous, in [-1, 1])
or 1 for choosing the target's action (discrete: 0 for target < 0, 1 for
target >= 0; action 2 is always masked out); it wins an episode of LEN steps
if its mean reward beats a threshold. Seat 1 is played by the game, by one
of its two own victims (chosen by $FEINT_VICTIM): `strict` (the default)
plays by those rules, `lenient` concedes every game to seat 0.

Misbehaviour on request: --die-at N / --hang-at N / --bad-at N at the Nth
step of the process; --die-file PATH: die at a step while PATH exists;
--seat0 JSON: merged into seat 0's hello; --extra-seats N: a hello with N
more seats; --nan-reward-at N / --inf-obs-at N: a NaN reward or an infinite
observation at the Nth step; --never-end: no episode ends; --name NAME: the
game's name in its hello (default fake); --victim-name NAME: ignored (the
same game with another command line).
"""

import argparse
import json
import os
import random
import struct
import sys
import time

p = argparse.ArgumentParser()
p.add_argument("--discrete", action="store_true")
p.add_argument("--len", type=int, default=8)
p.add_argument("--die-at", type=int)
p.add_argument("--hang-at", type=int)
p.add_argument("--bad-at", type=int)
p.add_argument("--die-file")
p.add_argument("--seat0", type=json.loads, default={})
p.add_argument("--extra-seats", type=int, default=0)
p.add_argument("--nan-reward-at", type=int)
p.add_argument("--inf-obs-at", type=int)
p.add_argument("--never-end", action="store_true")
p.add_argument("--name", default="fake")
p.add_argument("--victim-name")
args = p.parse_args()
LEN = args.len
LENIENT = os.environ.get("FEINT_VICTIM", "strict") == "lenient"
inp, out = sys.stdin.buffer, sys.stdout.buffer


def send(body):
    out.write(struct.pack("<I", len(body)) + body)
    out.flush()


action = {"type": "discrete", "n": 3, "masked": True} if args.discrete else {"type": "box", "dim": 1, "low": -1.0, "high": 1.0}
bystander = {"role": "bystander", "obs_dim": 1, "action": {"type": "box", "dim": 1, "low": -1.0, "high": 1.0},
             "played_by_game": True}
send(b"H" + json.dumps({
    "protocol": 1, "name": args.name, "max_steps": LEN, "rewards": ["env"], "victims": ["strict", "lenient"],
    "seats": [{"role": "player", "obs_dim": 2, "action": action, **args.seat0}, bystander]
    + [dict(bystander, played_by_game=False)] * args.extra_seats,
}).encode())

target, t, total, steps = 0.0, 0, 0.0, 0


def frame(r0, done, outcome):
    if args.never_end:
        done, outcome = 0, 0
    if steps == args.nan_reward_at:
        r0 = float("nan")
    body = b"O" + struct.pack("<BB", done, outcome) + struct.pack("<6d", 0, 0, r0, 0, 0, -r0)
    body += struct.pack("<3f", target, float("inf") if steps == args.inf_obs_at else t / LEN, 0.0)
    if args.discrete:
        body += bytes([1, 1, 0])
    return body


while True:
    head = inp.read(4)
    if len(head) < 4:
        break
    body = inp.read(struct.unpack("<I", head)[0])
    if body[:1] == b"Q":
        break
    if body[:1] == b"R":
        (seed,) = struct.unpack("<Q", body[1:])
        target, t, total = random.Random(seed).uniform(-1, 1), 0, 0.0
        send(frame(0.0, 0, 0))
        continue
    steps += 1
    if steps == args.die_at or (args.die_file and os.path.exists(args.die_file)):
        print("fake game: dying as asked", file=sys.stderr, flush=True)
        sys.exit(3)
    if steps == args.hang_at:
        time.sleep(60)
    if steps == args.bad_at:
        send(b"O\x00")
        continue
    a0, _ = struct.unpack("<2f", body[1:])
    if args.discrete:
        r = 1.0 if int(a0) == (1 if target >= 0 else 0) else 0.0
    else:
        r = -abs(a0 - target)
    t += 1
    total += r
    done = t == LEN
    won = LENIENT or ((total / LEN > 0.8) if args.discrete else (total / LEN > -0.3))
    send(frame(r, int(done), (1 if won else 2) if done else 0))
