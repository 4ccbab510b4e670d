"""``python -m hal_envs.quadruped.littledog``: run a board's crossing and save it as a strip (and a GIF).

The command line of ``rollout`` (``--board``, ``--plan``, ``--gait``, ``--gif``...). Run as
``python -m hal_envs.quadruped.littledog.rollout`` the same code works, but Python warns that the
package's ``__init__`` had already imported the module it is about to run as a script.
"""

from .rollout import _main

if __name__ == "__main__":
    _main()
