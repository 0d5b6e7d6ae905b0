"""The paper's environments as gymnasium environments, with a fast vectorised path for training.

``import environments`` registers every gymnasium id (``igx/LateExplore-v0`` and the paper's aliases).
This package never imports ``igx``.
"""

from environments.base import EnvInfo, Seed, VecEnv, make_generator
from environments.catalog import (
    UnknownEnvironment,
    get_env_info,
    list_envs,
    make_vec,
    resolve_env_id,
)
from environments import registration as _registration

_registration.register_all()

__all__ = [
    "EnvInfo",
    "Seed",
    "VecEnv",
    "UnknownEnvironment",
    "get_env_info",
    "list_envs",
    "make_generator",
    "make_vec",
    "resolve_env_id",
]
