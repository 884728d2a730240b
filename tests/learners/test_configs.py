"""Every shipped method config loads; unknown keys are rejected; the registry matches C2."""

from __future__ import annotations

import dataclasses

import pytest

from rarl_safe.learners import METHODS
from rarl_safe.learners.base import CommonConfig
from rarl_safe.learners.common.config import CONFIG_DIR, load_config, read_toml
from rarl_safe.learners.registry import MODULES, config_class, method_module


def test_method_ids_are_the_contract() -> None:
    assert METHODS == ("drarl", "rarl-ac", "mappo-l", "macpo", "biac", "mappo")
    assert set(MODULES) == set(METHODS)
    with pytest.raises(ValueError, match="valid methods"):
        method_module("ppo")


def test_every_shipped_toml_is_a_method() -> None:
    stems = sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))
    assert stems, "no shipped configs"
    assert set(stems) <= set(METHODS), stems


@pytest.mark.parametrize("method", METHODS)
def test_shipped_config_loads(method: str) -> None:
    path = CONFIG_DIR / f"{method}.toml"
    assert path.exists(), f"method {method} has no shipped config {path}"
    cls = config_class(method)
    cfg = load_config(cls, method)
    assert isinstance(cfg, CommonConfig)
    # the file sets only real fields, and every field has a docstring-documented default
    assert set(read_toml(path)) <= {f.name for f in dataclasses.fields(cls)}
    with pytest.raises(ValueError, match="unknown key"):
        load_config(cls, method, {"no_such_key": 1})
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gamma = 0.5  # type: ignore[misc]


def test_overrides_apply_and_nested_tables_merge() -> None:
    cls = config_class("mappo-l")
    cfg = load_config(cls, "mappo-l", {"rollout_steps": 32, "lagrange": {"mode": "pid"}})
    assert cfg.rollout_steps == 32 and cfg.lagrange.mode == "pid"
    assert cfg.lagrange.upper_bound == read_toml(CONFIG_DIR / "mappo-l.toml")["lagrange"][
        "upper_bound"]
    with pytest.raises(ValueError, match="unknown key"):
        load_config(cls, "mappo-l", {"lagrange": {"learning_rate": 1.0}})
    with pytest.raises(ValueError, match="learn_from"):
        load_config(cls, "mappo-l", {"learn_from": "both"})
