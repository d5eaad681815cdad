"""Gymnasium environments of the flexible manipulators (``flexarm.envs``): importing this module
registers them.

* :class:`FlexArmEnv` -- the two-link arm, ``"flexarm/TwoLinkFlexible-v0"`` (and any plant given by its
  configuration), and :class:`SingleLinkEnv` -- the single flexible link,
  ``"flexarm/SingleLinkFlexible-v0"``; their contract (observation, action, reward, episode, pickling)
  is :mod:`flexarm.control.gym_env`'s;
* :class:`FlexArmVectorEnv` and :class:`SingleLinkVectorEnv` -- N of them stepped by one call into the
  core over a pool of threads, bit for bit the single environment's episodes
  (:mod:`flexarm.control.vector_env`), the ids' vector entry points::

    import gymnasium
    import flexarm.envs

    env = gymnasium.make("flexarm/TwoLinkFlexible-v0", episode_length=5.0)
    envs = gymnasium.make_vec("flexarm/TwoLinkFlexible-v0", num_envs=64,
                              vectorization_mode="vector_entry_point", num_threads=2)

``gymnasium.make("flexarm.envs:flexarm/TwoLinkFlexible-v0")`` imports this module itself.  Gymnasium
is an optional dependency (``pip install gymnasium``, or the project's ``gym`` extra): ``import
flexarm`` does not import this module.
"""
from __future__ import annotations

try:
    import gymnasium
except ModuleNotFoundError as err:  # pragma: no cover - depends on the installation
    raise ModuleNotFoundError(f"flexarm.envs needs gymnasium ({err}); install it with "
                              "pip install \"gymnasium>=1.0\" (or the project's gym extra)",
                              name=err.name) from err

from .gym_env import PERIOD_TOLERANCE, FlexArmEnv, PlantEnv, measurement_vector, plant_envs
from .vector_env import FlexArmVectorEnv, default_threads
# the plants' own names, here under the public ones (each plant's environment is its flexarm.plants.<kind>.env)
from ..plants.single_link.env import ENV_ID as SINGLE_LINK_ENV_ID
from ..plants.single_link.env import SingleLinkEnv, SingleLinkVectorEnv
from ..plants.two_link.env import ENV_ID

#: Every plant's environment description (flexarm.control.gym_env.PlantEnv), by ``plant.kind``.
PLANT_ENVS = plant_envs()

__all__ = ["ENV_ID", "SINGLE_LINK_ENV_ID", "FlexArmEnv", "SingleLinkEnv", "FlexArmVectorEnv",
           "SingleLinkVectorEnv", "measurement_vector", "default_threads", "PLANT_ENVS", "PlantEnv", "PERIOD_TOLERANCE"]

# no TimeLimit: the environment truncates by itself at episode_length, whatever make() is given
# (the default episode is 5 s of 5 ms actions: 1000 steps, which env.spec.max_episode_steps reports)
for _env in PLANT_ENVS.values():
    if _env.env_id not in gymnasium.registry:
        gymnasium.register(id=_env.env_id, entry_point=_env.entry_point, vector_entry_point=_env.vector_entry_point)
del _env
