"""The step API as a Gymnasium environment (``pip install "lateral-study[gymnasium]"``).

``import sumo_bridge.gymenv`` registers ``LateralStudy-v0``::

    import gymnasium as gym
    import sumo_bridge.gymenv  # noqa: F401  (registers the environment)

    env = gym.make("LateralStudy-v0", duration_s=20.0, traffic=0, e_y0_m=0.3)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step([0.01])

One episode is one run of the scenario (keyword arguments as for :class:`sumo_bridge.env.Env`: Scenario
fields by name, ``out=``, ``backend=``, ...). The action is the road-wheel angle command [rad], held for
``action_period_s`` (default 0.01 s, one SUMO step); the action space is the steering limit. The
observation is the vector of :data:`sumo_bridge.env.OBS_FIELDS` (an ``Observation``'s fields in order;
``info["observation"]`` holds the named one); a missing leader gives ``leader_gap_m`` and ``ttc_s`` +inf.
The reward is ``-(y_L^2 + 0.1 e_psi^2) / (1 m^2)`` per step unless ``reward(obs, action)`` is given.
``terminated``: the run failed (it left the road, spun, ...: ``info["end_reason"]``) or reached the end of
its open route; ``truncated``: it reached its duration. ``info["result"]`` holds the RunResult at the end.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the extra is not installed
    raise ImportError('sumo_bridge.gymenv needs Gymnasium: pip install "lateral-study[gymnasium]"') from exc

from .env import OBS_FIELDS, Env, Observation

ENV_ID = "LateralStudy-v0"


def default_reward(obs: Observation, action: float) -> float:
    """-(y_L^2 + 0.1 e_psi^2): the look-ahead error the laws track, and some heading."""
    return -(obs.y_l_m ** 2 + 0.1 * obs.e_psi_rad ** 2)


class LateralEnv(gym.Env):
    """A Gymnasium environment over :class:`sumo_bridge.env.Env` (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario=None, *, action_period_s: float = 0.01,
                 reward: Callable[[Observation, float], float] | None = None, **kwargs):
        kwargs.setdefault("plot", False)
        self._args = (scenario, action_period_s, kwargs)
        self.env = Env(scenario, action_period_s=action_period_s, **kwargs)
        self.reward_fn = reward or default_reward
        dmax = self.env.delta_max_rad
        self.action_space = spaces.Box(-dmax, dmax, shape=(1,), dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(len(OBS_FIELDS),), dtype=np.float64)

    @staticmethod
    def vector(obs: Observation) -> np.ndarray:
        """The observation vector: NaN (no leader) as +inf, so it lies in the observation space."""
        v = obs.to_array()
        v[np.isnan(v)] = np.inf
        return v

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None and seed != self.env.scenario.seed:  # the traffic's and the noise's seed
            scenario, period, kwargs = self._args
            self.env.close()
            self.env = Env(scenario, action_period_s=period, **{**kwargs, "seed": int(seed)})
        obs = self.env.reset()
        return self.vector(obs), {"observation": obs}

    def step(self, action):
        a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        obs = self.env.step(a)
        info = {"observation": obs}
        terminated = truncated = False
        if self.env.done:
            res = self.env.result
            end = res.summary.get("end_reason", "")
            info.update(result=res, end_reason=end)
            truncated = end == "duration"
            terminated = not truncated
        r = float(self.reward_fn(obs, a))
        return self.vector(obs), (r if math.isfinite(r) else -1e6), terminated, truncated, info

    def close(self):
        self.env.close()


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="sumo_bridge.gymenv:LateralEnv")

__all__ = ["LateralEnv", "ENV_ID", "default_reward"]
