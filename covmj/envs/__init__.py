"""Learning environments over one ``Simulation`` (see ``docs/envs.md``).

| id / function                               | ecosystem  | module                       |
|---------------------------------------------|------------|------------------------------|
| ``covmj/Perturbation-v0``                    | Gymnasium  | ``covmj.envs.perturbation``  |
| ``covmj/Coverage-v0``                        | Gymnasium  | ``covmj.envs.coverage``      |
| ``covmj.envs.coverage_parallel_env(...)``    | PettingZoo | ``covmj.envs.marl``          |
| ``covmj.envs.dm.load("perturbation", ...)``  | dm_env     | ``covmj.envs.dm``            |

Importing this package is cheap: the env modules (and MuJoCo) load when an env is made.
"""

from __future__ import annotations

from typing import Any

ENV_IDS = {
    "covmj/Perturbation-v0": "covmj.envs.perturbation:PerturbationEnv",
    "covmj/Coverage-v0": "covmj.envs.coverage:CoverageEnv",
}


def register_envs() -> None:
    """Register the Gymnasium ids (string entry points: nothing heavy is imported); idempotent."""
    import gymnasium

    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, disable_env_checker=False)


def coverage_parallel_env(**kwargs: Any):
    """The PettingZoo parallel env of ``covmj.envs.marl.CoverageParallelEnv`` (same arguments)."""
    from covmj.envs.marl import CoverageParallelEnv

    return CoverageParallelEnv(**kwargs)


__all__ = ["ENV_IDS", "coverage_parallel_env", "register_envs"]
