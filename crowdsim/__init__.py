"""crowdsim: a simulator for the bipedal robot Digit walking among people.

Pedestrians live in a 2D Pymunk world (replayed from ETH/UCY or driven by reactive models);
Digit is an agent of a PettingZoo parallel environment, driven by a learned social path
planner, an OSQP step planner and an ALIP low level in MuJoCo.
"""

from importlib.metadata import version
from pathlib import Path

from crowdsim.errors import CrowdsimError, DataFormatError, UserError
from robot.numba_cache import drop_stale_caches

# before any kernel loads: numba's caches do not see changes to the kernels they inline, nor
# to Pymunk, whose Chipmunk structures the world kernels read
drop_stale_caches(Path(__file__).parent, extra=(f"pymunk {version('pymunk')}",))

__version__ = "0.1.0"

__all__ = [
    "CrowdsimError", "DataFormatError", "UserError", "__version__", "async_vec_env", "gym_env",
    "parallel_env", "vec_env",
]  # fmt: skip


def parallel_env(**config):  # noqa: ANN003, ANN201 - thin lazy re-export
    """Create the crowdsim PettingZoo ParallelEnv (see :mod:`crowdsim.env`)."""
    from crowdsim.env import parallel_env as _parallel_env

    return _parallel_env(**config)


def gym_env(**config):  # noqa: ANN003, ANN201 - thin lazy re-export
    """Create the single-agent Gymnasium view (see :mod:`crowdsim.gymnasium_env`)."""
    from crowdsim.gymnasium_env import gym_env as _gym_env

    return _gym_env(**config)



def vec_env(n_envs=2, n_procs=2, **kwargs):  # noqa: ANN001, ANN003, ANN201 - lazy re-export
    """Several envs as one Stable-Baselines3 VecEnv stepped by ``n_procs`` processes (see
    :mod:`crowdsim.vector_env`; needs the ``rl`` extra)."""
    from crowdsim.vector_env import vec_env as _vec_env

    return _vec_env(n_envs, n_procs, **kwargs)


def async_vec_env(n_envs=4, n_procs=2, batch_size=None, **kwargs):  # noqa: ANN001, ANN003, ANN201
    """Envs stepped asynchronously by ``n_procs`` worker processes, EnvPool's send / recv (see
    :mod:`crowdsim.async_vector_env`)."""
    from crowdsim.async_vector_env import async_vec_env as _async_vec_env

    return _async_vec_env(n_envs, n_procs, batch_size, **kwargs)
