"""The built-in tasks of rpsa-envs as ``gymnasium.Env`` objects."""

from __future__ import annotations

import inspect
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from . import _core


_GL_HELP = (
    "render_mode='rgb_array' needs an OpenGL context for MuJoCo's renderer: set "
    "MUJOCO_GL=egl (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or "
    "MUJOCO_GL=osmesa (Debian: apt-get install libosmesa6) before importing rpsa"
)


class _MujocoView:
    """Gymnasium's ``MujocoRenderer`` on an ``MjModel`` of the task's MJCF file,
    drawing the Rust env's state: the camera settings, image size and
    framebuffer sizing of Gymnasium's ``MujocoEnv`` for the task's class."""

    def __init__(self, env_id: str, kwargs: dict, width: int, height: int):
        import mujoco
        from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer
        from gymnasium.envs.registration import load_env_creator

        creator: Any = load_env_creator(str(gym.spec(env_id).entry_point))
        params = inspect.signature(creator.__init__).parameters
        xml = kwargs.get("xml_file", params["xml_file"].default)
        # rpsa-envs' rule: a bare name is one of Gymnasium's (hash-checked) assets.
        path = xml if "/" in xml else os.path.join(os.environ["RPSA_ASSETS_DIR"], xml)
        self._mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_path(path)
        vis = self.model.vis.global_
        vis.offwidth = max(vis.offwidth, width)
        vis.offheight = max(vis.offheight, height)
        self.data = mujoco.MjData(self.model)
        self._renderer = MujocoRenderer(
            self.model, self.data, params["default_camera_config"].default, width, height
        )

    def render(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """The image of state (qpos, qvel): its kinematics (mj_forward), drawn."""
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        self._mujoco.mj_forward(self.model, self.data)
        try:
            return self._renderer.render("rgb_array")
        except Exception as e:  # no GL context: say what to install
            raise RuntimeError(f"{_GL_HELP} ({type(e).__name__}: {e})") from e

    def close(self) -> None:
        self._renderer.close()


def env_ids() -> list[str]:
    """The IDs ``make`` accepts (``rpsa env list``)."""
    return [i for i, _ in _core.env_ids()]


class RustEnv(gym.Env):
    """A task of rpsa-envs (Rust; MuJoCo 3.17.0 for the v5 tasks) behind
    Gymnasium's API: ``reset(seed=, options=)`` -> (obs, info), ``step(a)`` ->
    (obs, reward, terminated, truncated, info), with Gymnasium 1.4.0's spaces,
    dtypes, time limit and info keys.

    ``reset(seed=s)`` draws the reset noise from rpsa's stream of ``s`` (the same
    initial state as ``rpsa`` itself, not the same as Gymnasium's for that seed);
    ``reset()`` without a seed takes a seed from ``self.np_random``. From the same
    state (``set_state``) and actions, trajectories equal ``gymnasium.make``'s.
    Actions reach the simulator unclipped, as in Gymnasium; a float32 action
    (``action_space.sample()``) has its control cost computed in float32 with
    NumPy's summation order, as Gymnasium computes it: with float32 actions,
    observations and rewards agree bit for bit with ``gymnasium.make``'s on
    every task. Float64 actions keep rpsa's trainer numerics (sums left to
    right), which differ from NumPy's in the last bit on Ant, Humanoid and
    (rarely) Pendulum.

    ``render_mode="rgb_array"`` (MuJoCo tasks): ``render()`` returns the
    ``(480, 480, 3)`` uint8 image Gymnasium's ``MujocoRenderer`` draws (its
    camera settings for the task) of the current state, through MuJoCo's
    OpenGL renderer (``MUJOCO_GL=egl`` or ``osmesa`` where there is no
    display). After a step Gymnasium draws the kinematics ``mj_step`` computed
    before its last integration, rpsa those of the state it returns: the same
    image after ``reset``/``set_state``, a one-substep difference after steps.
    ``"human"`` is not supported.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        id: str,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ):
        self._env = _core.Env(id, kwargs, max_episode_steps)
        dt = self._env.dt
        if dt is None:  # classic control: no renderer
            self.metadata = {"render_modes": []}
        else:  # a MuJoCo task: Gymnasium's render_fps
            self.metadata = {"render_modes": ["rgb_array"], "render_fps": int(np.round(1.0 / dt))}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            if render_mode == "human":
                raise ValueError(
                    f"{id}: render_mode='human' (a window) is not supported by rpsa.make; "
                    "use render_mode='rgb_array' and show the (H, W, 3) arrays of render(), "
                    "or gymnasium.make(id, render_mode='human')"
                )
            raise ValueError(
                f"{id}: render_mode={render_mode!r} is not supported; "
                f"allowed: {self.metadata['render_modes'] + [None]}"
            )
        self.render_mode = render_mode
        self._view = None
        if render_mode == "rgb_array":
            self._view = _MujocoView(id, kwargs, 480, 480)
        self._obs_dtype = np.dtype(self._env.obs_dtype)
        self.observation_space = gym.spaces.Box(
            self._env.obs_low.astype(self._obs_dtype),
            self._env.obs_high.astype(self._obs_dtype),
            dtype=self._obs_dtype,
        )
        self.action_space = gym.spaces.Box(
            self._env.act_low.astype(np.float32),
            self._env.act_high.astype(np.float32),
            dtype=np.float32,
        )
        self._float32 = self._obs_dtype == np.float32
        self.spec = EnvSpec(
            id=id,
            entry_point="rpsa.envs:RustEnv",
            max_episode_steps=self._env.max_episode_steps,
            # gymnasium.make(env.spec) makes this env again (check_env does).
            kwargs={"id": id, "max_episode_steps": max_episode_steps, **kwargs},
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**63 - 1))
        obs, info = self._env.reset(seed)
        if self._float32:
            obs = obs.astype(np.float32)
        return obs, info

    def step(self, action):
        # Gymnasium computes the action's terms (control costs) in the
        # action's dtype: float32 ones, as action_space.sample() gives, in
        # float32 with NumPy's summation order.
        float32 = np.asarray(action).dtype == np.float32
        obs, reward, terminated, truncated, info = self._env.step(action, float32)
        if self._float32:
            obs = obs.astype(np.float32)
        return obs, reward, terminated, truncated, info

    def set_state(self, qpos, qvel=None):
        """MuJoCo tasks: Gymnasium's ``set_state(qpos, qvel)``. Classic control:
        ``set_state(state)`` with the state Gymnasium stores (Pendulum [θ, θ̇],
        MountainCar [position, velocity]). Call it after ``reset``; it also
        restarts the time limit's count. Returns the observation of that state."""
        obs = self._env.set_state(qpos, qvel)
        if self._float32:
            obs = obs.astype(np.float32)
        return obs

    def get_state(self):
        """The current state, as ``set_state`` takes it: ``(qpos, qvel)``
        (float64 copies) for the MuJoCo tasks, ``(state, None)`` for classic
        control."""
        return self._env.state()

    def render(self):
        """``render_mode="rgb_array"``: an ``(H, W, 3)`` uint8 image of the
        current state (Gymnasium's camera for the task); ``None`` without a
        render mode, as Gymnasium."""
        if self._view is None:
            if self.render_mode is None:
                gym.logger.warn(
                    "You are calling render method without specifying any render mode. "
                    "You can specify the render_mode at initialization, "
                    f'e.g. rpsa.make("{self.spec.id}", render_mode="rgb_array")'
                )
            return None
        qpos, qvel = self._env.state()
        return self._view.render(qpos, qvel)

    def close(self):
        if self._view is not None:
            self._view.close()
            self._view = None
        super().close()

    def __repr__(self) -> str:
        return f"<RustEnv {self._env.id}>"


def make(
    id: str, max_episode_steps: int | None = None, render_mode: str | None = None, **kwargs: Any
) -> RustEnv:
    """``gymnasium.make(id, max_episode_steps=..., render_mode=..., **kwargs)`` on
    rpsa's Rust task: a ``gymnasium.Env`` with the time limit Gymnasium registers.
    Keyword arguments are the task's constructor arguments (an unknown one is a
    ValueError listing the accepted ones); ranges may use ``float('inf')``.
    ``render_mode``: ``None`` or ``"rgb_array"`` (MuJoCo tasks)."""
    return RustEnv(id, max_episode_steps=max_episode_steps, render_mode=render_mode, **kwargs)
