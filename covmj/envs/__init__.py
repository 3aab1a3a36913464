"""Learning environments over one ``Simulation`` (see ``docs/envs.md``).

| id / function                               | ecosystem  | module                       |
|---------------------------------------------|------------|------------------------------|
| ``covmj/Perturbation-v0``                    | Gymnasium  | ``covmj.envs.perturbation``  |
| ``covmj/Perturbation-v1``                    | Gymnasium  | ``covmj.envs.perturbation_v1``|
| ``covmj/Coverage-v0``, ``covmj/Coverage-v1``  | Gymnasium  | ``covmj.envs.coverage``      |
| ``covmj.envs.coverage_parallel_env(...)``    | PettingZoo | ``covmj.envs.marl``          |
| ``covmj.envs.dm.load("perturbation", ...)``  | dm_env     | ``covmj.envs.dm``            |

Importing this package is cheap: the env modules (and MuJoCo) load when an env is made.
"""

from __future__ import annotations

from typing import Any

ENV_IDS = {
    "covmj/Perturbation-v0": "covmj.envs.perturbation:PerturbationEnv",
    "covmj/Perturbation-v1": "covmj.envs.perturbation_v1:PerturbationV1Env",
    "covmj/Coverage-v0": "covmj.envs.coverage:CoverageEnv",
    "covmj/Coverage-v1": "covmj.envs.coverage:CoverageV1Env",
}
# Steps of an episode with the default arguments (Gymnasium's TimeLimit; the envs truncate themselves too).
# Longer episodes (episode_seconds) need gymnasium.make(..., max_episode_steps=N) or -1 (no TimeLimit).
MAX_EPISODE_STEPS = {"covmj/Perturbation-v0": 40, "covmj/Perturbation-v1": 21, "covmj/Coverage-v0": 4200,
                     "covmj/Coverage-v1": 420}


def register_envs() -> None:
    """Register the Gymnasium ids (string entry points: nothing heavy is imported); idempotent."""
    import gymnasium

    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=False,
                               max_episode_steps=MAX_EPISODE_STEPS[env_id])


def coverage_parallel_env(**kwargs: Any):
    """The PettingZoo parallel env of ``covmj.envs.marl.CoverageParallelEnv`` (same arguments)."""
    from covmj.envs.marl import CoverageParallelEnv

    return CoverageParallelEnv(**kwargs)


__all__ = ["ENV_IDS", "MAX_EPISODE_STEPS", "coverage_parallel_env", "register_envs"]
