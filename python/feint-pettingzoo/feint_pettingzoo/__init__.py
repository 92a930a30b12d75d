"""Serve a PettingZoo environment to feint over its game protocol
(docs/PROTOCOL.md): `serve_parallel` (parallel API) and `serve_aec` (AEC API),
with the victim a Python callable. `feint_pettingzoo.examples.simple_push`
is a complete game: mpe2's simple_push_v3 with a heuristic victim."""

from .server import serve_aec, serve_parallel

__all__ = ["serve_aec", "serve_parallel"]
