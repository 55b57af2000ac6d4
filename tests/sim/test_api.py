import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import sim
from uavfleet.core import OBS_CHANNELS
from uavfleet.core.observation import Phase

SPEC = "random:7x9:0.1:3:steps=60"


def test_passes_the_pettingzoo_parallel_api_test():
    parallel_api_test(sim.make_env(SPEC), num_cycles=300)


def test_passes_the_pettingzoo_seed_test():
    parallel_seed_test(lambda: sim.make_env(SPEC, obs_noise=0.05))


class _BoolMaskEnv(sim.CoverageEnv):
    """The env as it was before the int8 masks: what the API test must catch."""

    def _infos(self, new_cell, illegal):
        infos = super()._infos(new_cell, illegal)
        for info in infos.values():
            info["action_mask"] = info["action_mask"].astype(bool)
        return infos


def test_the_api_test_samples_with_the_mask_and_refuses_a_bool_one():
    env = sim.make_env(SPEC)
    bool_env = _BoolMaskEnv(env.source, env.options)
    with pytest.raises(AssertionError, match="int8"):
        parallel_api_test(bool_env, num_cycles=50)


def test_actions_sampled_with_the_mask_are_legal_and_the_mask_is_int8_everywhere():
    # One UAV: with several, two legal moves into the same cell still collide.
    env = sim.make_env("random:7x9:0.1:1:steps=60")
    _, infos = env.reset(seed=3)
    for _ in range(60):
        masks = {a: infos[a]["action_mask"] for a in env.agents}
        assert all(m.dtype == np.int8 for m in masks.values())
        np.testing.assert_array_equal(np.stack(list(masks.values())), env.action_masks())
        actions = {a: int(env.action_space(a).sample(mask=m)) for a, m in masks.items()}
        assert all(masks[a][act] == 1 for a, act in actions.items())
        _, _, term, trunc, infos = env.step(actions)
        assert not any(infos[a]["illegal"] for a in actions)
        if any(term.values()) or any(trunc.values()):
            break
    venv = sim.make_vector_env(SPEC, num_envs=2)
    venv.reset(seed=0)
    assert venv.action_masks().dtype == np.int8


def test_infos_hold_numbers_and_arrays_and_name_the_phase_codes():
    env = sim.make_env(SPEC)
    _, infos = env.reset(seed=0)
    names = env.metadata["phase_names"]
    assert names[Phase.EXPLORING] == "exploring" and len(names) == len(Phase)
    for info in infos.values():
        for key, value in info.items():
            assert isinstance(value, (int, float, bool, np.ndarray, np.generic)), key
        assert names[info["phase"]] == "exploring"


def test_spaces_agents_and_state_on_a_non_square_grid():
    env = sim.make_env("random:6x9:0.1:2:pad=7x10")
    assert env.possible_agents == ["uav_0", "uav_1"]
    assert env.observation_space("uav_0").shape == (7, 7, 10)
    assert env.action_space("uav_1").n == 5
    assert env.metadata["render_modes"] == ["ansi", "rgb_array"]
    obs, infos = env.reset(seed=4)
    assert obs["uav_0"].shape == (7, 7, 10) and obs["uav_0"].dtype == np.float32
    assert infos["uav_1"]["action_mask"].shape == (5,) and infos["uav_1"]["action_mask"][0]
    state = env.state()
    assert state.shape == env.state_space.shape == (len(env.state_channels), 7, 10)
    assert sim.OBS_CHANNELS == OBS_CHANNELS
    # padding reads as obstacle
    assert obs["uav_0"][0][6, :].all() and obs["uav_0"][0][:, 9].all()


def test_accepts_scenario_file_list_and_rejects_bad_input(tmp_path, make_scenario):
    a = make_scenario(["....", "...."], [(0, 0)], (0, 0), name="a")
    b = make_scenario(["..#.", "...."], [(1, 0)], (1, 0), name="b")
    env = sim.make_env([a, b])
    env.reset(seed=0)
    assert env.scenario is a
    env.reset()
    assert env.scenario is b
    path = tmp_path / "s.json"
    path.write_text('{"scenarios": [' + __import__("json").dumps(a.to_dict()) + "]}")
    assert sim.make_env(str(path)).grid_shape == (2, 4)
    with pytest.raises(sim.SimConfigError, match="neither a spec"):
        sim.make_env(str(tmp_path / "missing.json"))
    with pytest.raises(sim.SimConfigError, match="unknown env option"):
        sim.make_env(a, comm_los=0.1)
    with pytest.raises(sim.SimConfigError, match="grid shape"):
        sim.make_env([a, make_scenario(["..."], [(0, 0)], (0, 0))])
    with pytest.raises(sim.CommConfigError, match="per-agent"):
        sim.make_env(a, comm="shared", comm_loss=0.5)


def test_vector_env_contract():
    venv = sim.make_vector_env("random:6x8:0.1:3:steps=30", num_envs=5)
    assert (venv.num_envs, venv.num_agents, venv.grid_shape) == (5, 3, (6, 8))
    assert venv.obs_shape == (7, 6, 8)
    obs = venv.reset(seed=0)
    assert obs.shape == (5, 3, 7, 6, 8) and obs.dtype == np.float32
    masks = venv.action_masks()
    assert masks.shape == (5, 3, 5) and masks.dtype == np.int8 and masks[..., 0].all()
    state = venv.state()
    assert state.shape == (5, *venv.state_shape) and state.dtype == np.float32
    rng = np.random.default_rng(0)
    ended = 0
    kept: list = []
    for _ in range(40):
        out = venv.step(rng.integers(0, 5, (5, 3)))
        kept.append((out.rewards, out.rewards.copy(), out.terminated, out.terminated.copy()))
        assert out.obs.shape == obs.shape and out.rewards.shape == (5, 3)
        assert out.rewards.dtype == np.float32 and out.coverage.dtype == np.float32
        assert out.terminated.shape == out.truncated.shape == (5,)
        assert len(out.episodes) == int((out.terminated | out.truncated).sum())
        for ep in out.episodes:
            d = ep.to_dict()
            assert d["steps"] == 30 or d["terminated"]
            assert np.asarray(d["owner"]).shape == (6, 8)
        ended += len(out.episodes)
    assert ended >= 5  # every env hit the 30-step budget once
    # each step's arrays are the caller's own: later steps do not overwrite them
    for rewards, rewards_then, terminated, terminated_then in kept:
        np.testing.assert_array_equal(rewards, rewards_then)
        np.testing.assert_array_equal(terminated, terminated_then)


def test_pinned_scenarios_stay_with_their_env(make_scenario):
    scns = [
        make_scenario(["....", "...."], [(0, c)], (0, c), max_steps=3, name=f"s{c}")
        for c in range(4)
    ]
    venv = sim.make_vector_env(scns, num_envs=4)
    venv.reset(seed=1)
    for _ in range(7):
        out = venv.step(np.zeros((4, 1), dtype=np.int64))
        for ep in out.episodes:
            assert ep.scenario == f"s{ep.env_index}"
    assert [s.name for s in venv.scenarios] == ["s0", "s1", "s2", "s3"]


def test_step_after_episode_end_is_refused(make_scenario):
    env = sim.make_env(make_scenario(["..."], [(0, 0)], (0, 0), max_steps=1))
    env.reset(seed=0)
    env.step({"uav_0": 0})
    assert env.agents == []
    with pytest.raises(sim.SimConfigError, match="reset"):
        env.step({"uav_0": 0})


def test_bad_actions_and_options_are_refused(make_scenario):
    scn = make_scenario(["...", "..."], [(0, 0), (1, 2)], (0, 0))
    venv = sim.make_vector_env([scn], num_envs=1)
    with pytest.raises(sim.SimConfigError, match="reset"):
        venv.step(np.zeros((1, 2), dtype=np.int64))
    venv.reset(seed=0)
    before = venv.world.pos.copy()
    with pytest.raises(ValueError, match=r"0\.\.4"):
        venv.step(np.array([[0, 5]]))
    np.testing.assert_array_equal(venv.world.pos, before)  # nothing moved
    with pytest.raises(sim.SimConfigError, match="obs_noise"):
        sim.make_env(scn, obs_noise=1.5)
    with pytest.raises(sim.SimConfigError, match="return_margin"):
        sim.make_env(scn, return_margin=-1)
    with pytest.raises(sim.SimConfigError, match="rewards"):
        sim.make_env(scn, rewards=3)
    with pytest.raises(sim.CommConfigError, match="probability"):
        sim.make_env(scn, comm="per-agent", comm_loss=2.0)
    with pytest.raises(sim.CommConfigError, match="unknown comm mode"):
        sim.make_env(scn, comm="radio")
    with pytest.raises(sim.SimConfigError, match="up to 62"):
        sim.make_env("random:10x10:0.0:63")
    with pytest.raises(sim.SimConfigError, match="num_envs"):
        sim.make_vector_env([scn], num_envs=0)
    env = sim.make_env(scn, rewards={"lazy": 0.0})
    assert env.options.rewards.lazy == 0.0 and env.options.rewards.new_cell == 2.0


def test_values_past_any_real_run_are_refused_before_anything_is_allocated(make_scenario):
    """Each was a traceback: a 65 TiB delay queue, an int64 overflow, a NaN-trained policy."""
    from uavfleet.core.errors import UavfleetError

    scn = make_scenario(["...", "..."], [(0, 0), (1, 2)], (0, 0))
    with pytest.raises(sim.CommConfigError, match=r"comm delay must be in 0\.\.1000 steps"):
        sim.make_env(scn, comm="per-agent", comm_delay=10**12)
    assert sim.make_env(scn, comm="per-agent", comm_delay=1000).options.comm.delay == 1000
    for weight in (float("nan"), float("inf")):
        with pytest.raises(UavfleetError, match="reward weights must be finite numbers"):
            sim.make_env(scn, rewards={"new_cell": weight})
    with pytest.raises(UavfleetError, match=r"steps must be an integer in 1\.\.1000000"):
        sim.make_env("random:8x8:0.1:2:steps=99999999999999999999")
    with pytest.raises(UavfleetError, match=r"max_steps must be in 1\.\.1000000"):
        make_scenario(["..."], [(0, 0)], (0, 0), max_steps=10**20)
    with pytest.raises(sim.SimConfigError, match="empty env spec"):
        sim.make_env("")  # it used to read the current folder as the scenario file


def test_critic_state_channels(make_scenario):
    scn = make_scenario(["....", "...."], [(0, 0), (1, 3)], (1, 0), max_steps=10)
    env = sim.make_env(scn)
    env.reset(seed=0)
    env.step({"uav_0": 4, "uav_1": 0})
    state = env.state()
    ch = {name: state[i] for i, name in enumerate(env.state_channels)}
    assert len(env.state_channels) == 6 + 2 * 2
    assert ch["obstacle"].sum() == 0
    assert ch["explored"].sum() == 3 and ch["explored"][0, 1] == 1
    assert ch["base"][1, 0] == 1 and ch["base"].sum() == 1
    assert np.allclose(ch["time_left"], 0.9)
    assert ch["uav_0"][0, 1] == 1 and ch["uav_0"].sum() == 1
    assert ch["uav_1"][1, 3] == 1
    assert np.allclose(ch["phase_0"], 1 / 3)
    assert ch["visitation"][0, 1] == 0.25


def test_importing_sim_leaves_the_mock_vehicle_half_alone():
    import json
    import subprocess
    import sys

    code = "import sys, json, sim; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    mods = set(json.loads(out.stdout))
    assert not {m for m in mods if m.startswith("sim.mock")}
    assert "pymavlink" not in {m.split(".")[0] for m in mods}
