"""The simulator as a Gymnasium environment, ``SpotVapor-v0`` (env.py), and a planner that drives it (agent.py).

Registration: ``register_envs()`` puts SpotVapor-v0 into Gymnasium's registry. Importing this module calls it;
``import spot_vapor`` calls it when Gymnasium is already imported (importing Gymnasium for every ``spot-vapor``
command would cost about 0.2 s). So any of these works::

    import gymnasium, spot_vapor;  gymnasium.make("SpotVapor-v0", world="scenario1")
    gymnasium.make("spot_vapor.gym:SpotVapor-v0", world="scenario1")      # imports this module itself

The env class (env.py) loads the simulator and torch-free perception only when an environment is made.
"""

from __future__ import annotations

ENV_ID = "SpotVapor-v0"
ENTRY_POINT = "spot_vapor.gym.env:SpotVaporEnv"


def register_envs() -> None:
    """Register SpotVapor-v0 with Gymnasium (once; a second call changes nothing)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        # No max_episode_steps: the world's time limit ends an episode (truncated), as it ends a trial.
        register(id=ENV_ID, entry_point=ENTRY_POINT)


register_envs()
