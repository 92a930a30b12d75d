"""The wire format of feint's game protocol, version 1 (docs/PROTOCOL.md).

Every message is a frame: a little-endian u32 length, then that many bytes,
the first of which is the message type. Floats travel as raw little-endian
float32 (observations, actions) and float64 (rewards), never as text.
"""

import json
import struct

import numpy as np

PROTOCOL = 1
HELLO, RESET, STEP, OBSERVATION, ERROR, QUIT = b"H", b"R", b"S", b"O", b"E", b"Q"
OUTCOME = {None: 0, 0: 1, 1: 2, "tie": 3, "truncated": 4}


class ProtocolError(Exception):
    """feint sent something this adapter cannot read."""


def read_frame(stream):
    """The next frame's bytes, or None at the end of the input."""
    head = stream.read(4)
    if len(head) < 4:
        return None
    (n,) = struct.unpack("<I", head)
    body = stream.read(n)
    if len(body) < n:
        raise ProtocolError(f"a frame of {n} bytes was cut short at {len(body)}")
    return body


def write_frame(stream, body):
    stream.write(struct.pack("<I", len(body)))
    stream.write(body)
    stream.flush()


def hello(name, max_steps, seats, victim_seat=None, rewards=("env",), victims=()):
    """The H frame: `seats` is two dicts (role, obs_dim, action, played_by_game);
    `victims` names the game's own victims for its played_by_game seat."""
    spec = {"protocol": PROTOCOL, "name": name, "max_steps": int(max_steps), "seats": seats, "rewards": list(rewards)}
    if victim_seat is not None:
        spec["victim_seat"] = victim_seat
    if victims:
        spec["victims"] = list(victims)
    return HELLO + json.dumps(spec).encode()


def observation(obs, rewards, done=False, outcome=None, masks=(None, None)):
    """The O frame: both seats' float32 observations, (dense, sparse, env)
    float64 rewards per seat, done, the outcome (None, 0, 1, "tie", or
    "truncated": a tie by a time limit, which feint's training bootstraps), and
    the masks of seats with a masked discrete action space."""
    parts = [OBSERVATION, struct.pack("<BB", int(bool(done)), OUTCOME[outcome] if done else 0)]
    parts.append(np.asarray(rewards, dtype="<f8").reshape(6).tobytes())
    for o in obs:
        parts.append(np.asarray(o, dtype="<f4").ravel().tobytes())
    for m in masks:
        if m is not None:
            parts.append(np.asarray(m, dtype=bool).astype(np.uint8).tobytes())
    return b"".join(parts)


def error(message):
    return ERROR + str(message).encode()
