"""TrainConfig: presets, TOML files, overrides, derived sizes, validation messages."""

from __future__ import annotations

import dataclasses

import pytest

from uavfleet.train.config import (
    PRESETS,
    ConfigError,
    TrainConfig,
    build_config,
    field_docs,
    from_dict,
    load_toml,
    to_toml,
)


def test_paper_preset_has_the_papers_hyperparameters():
    cfg = build_config("paper")
    assert (cfg.learning_rate, cfg.max_grad_norm, cfg.weight_decay, cfg.gamma) == (
        1e-3,
        1.0,
        1e-4,
        0.9,
    )
    assert cfg.env == ("random:20x20:0.1:3:steps=500",)
    assert cfg.grid_shape == (20, 20) and cfg.num_agents == 3


def test_derived_sizes():
    cfg = from_dict({"num_envs": 10, "num_steps": 7, "total_steps": 1000, "minibatch_size": 30})
    assert cfg.batch_size == 10 * 7 * 3
    assert cfg.num_updates == 1000 // 70


def test_fast_preset_mixes_padded_maps_with_a_split_of_envs():
    cfg = build_config("fast")
    assert len(cfg.env) == 2 and "pad=20x20" in cfg.env[1]
    assert sum(cfg.env_counts) == cfg.num_envs
    assert cfg.env_counts[0] == 3 * cfg.env_counts[1]


def test_config_is_frozen_and_slotted():
    cfg = TrainConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.seed = 3  # type: ignore[misc]
    assert not hasattr(cfg, "__dict__")


def test_every_field_has_a_docstring():
    docs = field_docs()
    missing = [f.name for f in dataclasses.fields(TrainConfig) if f.name not in docs]
    assert not missing


def test_toml_file_then_overrides_then_flags(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(
        'preset = "paper"\nnum_envs = 16\nhidden = [64, 64]\n[rewards]\nnew_cell = 3.0\n'
    )
    cfg = build_config(
        None, path, ["num_envs=32", "rewards.lazy=-2", "mode=shared"], seed=7, total_steps=None
    )
    assert cfg.num_envs == 32 and cfg.hidden == (64, 64) and cfg.seed == 7
    assert cfg.gamma == 0.9  # from the paper preset named in the file
    assert cfg.mode == "shared"
    assert dict(cfg.rewards) == {"new_cell": 3.0, "lazy": -2}


def test_to_toml_round_trips(tmp_path):
    cfg = build_config("fast", None, ["rewards.new_cell=1.5", "target_kl=0.05"])
    path = tmp_path / "c.toml"
    path.write_text(to_toml(cfg))
    again = from_dict(load_toml(path))
    assert again == cfg


@pytest.mark.parametrize(
    ("override", "words"),
    [
        ("gamma=1.5", ["gamma", "1.5"]),
        ("mode=qmix", ["mode", "qmix"]),
        ("num_envs=0", ["num_envs", "0"]),
        ("learning_rate=fast", ["learning_rate", "fast"]),
        ("nonsense=1", ["nonsense"]),
        ("env=random:20x20", ["env", "random:20x20"]),
        ("share_experience=true", ["share_experience", "ippo"]),
        ("minibatch_size=100000", ["minibatch_size", "100000"]),
        ("hidden=[]", ["hidden"]),
        # internal errors before the bounds (an overflow, a dimension past numpy's, a seeder)
        ("num_envs=99999999999999999999", ["num_envs", "1..4096"]),
        ("num_steps=1000000000", ["num_steps", "1..100000"]),
        ("seed=-1", ["seed", "-1", "0..4294967295"]),
        ("seed=99999999999999999999", ["seed", "0..4294967295"]),
        ("rewards.new_cell=nan", ["rewards", "finite"]),
    ],
)
def test_bad_values_name_the_key_and_the_value(override, words):
    with pytest.raises(ConfigError) as info:
        build_config("fast", None, [override])
    for word in words:
        assert word in str(info.value)


def test_imitation_is_refused_for_fleets_its_uint8_samples_cannot_hold():
    # 22 done UAVs on the base would read 264 in a byte (stored as 8): refused, not corrupted
    with pytest.raises(ConfigError, match="up to 21 UAVs; env has 23"):
        from_dict({"env": ["random:20x20:0.0:23"], "imitate_teacher": "greedy"})
    assert from_dict({"env": ["random:20x20:0.0:21"], "imitate_teacher": "greedy"}).num_agents == 21
    assert from_dict({"env": ["random:20x20:0.0:23"]}).num_agents == 23  # PPO alone: float32


def test_specs_with_different_grids_are_refused():
    with pytest.raises(ConfigError, match="pad=HxW"):
        from_dict({"env": ["random:20x20:0.1:3", "random:12x12:0.1:3"]})


def test_unknown_preset_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="preset"):
        build_config("best")
    with pytest.raises(ConfigError, match="cannot read"):
        build_config(None, tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("num_envs = = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        build_config(None, bad)


def test_presets_are_valid():
    for name in PRESETS:
        assert build_config(name).num_updates >= 1
