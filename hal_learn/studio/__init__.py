"""The advice studio: a local web page where a person gives HAL advice (paper, Figure 3).

``hal studio`` serves it on 127.0.0.1. Two domains: terrain (draw LittleDog's body path, correct
its footholds, Learn, Walk in MuJoCo) and the multi-room gridworld (draw a room path, pick greedy
cells, Learn, see the suboptimality under the true reward). The sessions
(:mod:`.terrain`, :mod:`.gridworld`) know no web framework; :mod:`.app` is the ASGI app
(Starlette) over them. This is the top floor, like the CLI: ``import hal_learn`` never imports it.
"""

from .app import DEFAULT_ADVICE_DIR, DEFAULT_PORT, create_app, serve

__all__ = ["create_app", "serve", "DEFAULT_ADVICE_DIR", "DEFAULT_PORT"]
