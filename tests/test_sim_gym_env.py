"""PickPlaceEnv: passes gymnasium's check_env; teacher actions succeed, bad ones do not."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from empirobot.sim.gym_env import PickPlaceEnv  # noqa: E402


def test_check_env() -> None:
    env = PickPlaceEnv(render_mode="rgb_array")
    check_env(env, skip_render_check=False)
    env.close()


def test_teacher_action_succeeds_and_random_fails() -> None:
    env = PickPlaceEnv()
    obs, info = env.reset(seed=4)
    assert info["perceived"] and obs["features"].shape == (6,)
    assert obs["image"].shape == (480, 640, 3)
    cell = env.cell
    grasp = cell.teacher.grasp_joints("A")
    # before the grasp the oracle puts the tip over B's centre (A sits ~0.2 mm off the tip)
    place = cell.truth.place_target_joints()
    _, reward, terminated, truncated, info = env.step(np.r_[grasp, place].astype(np.float32))
    assert terminated and not truncated
    assert reward == 1.0 and info["is_success"] and info["grasp_error_mm"] < 0.5
    env.reset(seed=4)
    _, reward, _, _, info = env.step(np.zeros(8, np.float32))
    assert reward == 0.0 and not info["is_success"] and not info["grasped"]
    with pytest.raises(ValueError, match="8 joint"):
        env.step(np.zeros(3))
