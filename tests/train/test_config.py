"""Training configs: the shipped ones load, overrides are checked against the schema,
and a run's resolved config reloads to the same config."""

from __future__ import annotations

from pathlib import Path

import pytest

from contextnet3d.models import list_models
from contextnet3d.train.config import ConfigError, load_config, save_config, shipped_configs


def test_every_task_ships_a_paper_and_a_tiny_config() -> None:
    assert {"paper_cls", "paper_partseg", "paper_semseg", "tiny_cls", "tiny_partseg", "tiny_semseg"} <= set(
        shipped_configs()
    )


@pytest.mark.parametrize("name", ["paper_cls", "paper_partseg", "paper_semseg", "tiny_cls", "tiny_partseg", "tiny_semseg"])
def test_shipped_configs_name_real_models_of_their_task(name: str) -> None:
    config = load_config(name)
    assert config.model.name in list_models()
    assert config.task == name.split("_")[1]


def test_paper_configs_carry_pointnets_published_recipes() -> None:
    # reference-semantics.md, "Training settings of the reference implementations".
    cls, part, sem = load_config("paper_cls"), load_config("paper_partseg"), load_config("paper_semseg")
    assert (cls.data.num_points, cls.optim.batch_size, cls.optim.epochs) == (1024, 32, 250)
    assert (cls.optim.lr, cls.optim.lr_decay, cls.optim.lr_decay_samples) == (0.001, 0.7, 200_000)
    assert (cls.augment.rotate, cls.augment.jitter_sigma, cls.augment.jitter_clip) == ("y", 0.01, 0.05)
    assert (part.data.num_points, part.optim.batch_size, part.optim.epochs) == (2048, 32, 200)
    assert (part.optim.lr_decay, part.optim.lr_decay_samples, part.optim.bn_decay_samples) == (0.5, 337_620, 675_240)
    assert (sem.data.num_points, sem.optim.batch_size, sem.optim.epochs) == (4096, 24, 50)
    assert (sem.optim.lr_decay, sem.optim.lr_decay_samples, sem.augment.rotate) == (0.5, 300_000, "none")
    for config in (cls, part, sem):
        assert (config.optim.optimizer, config.optim.bn_momentum, config.optim.bn_momentum_min) == ("adam", 0.5, 0.01)


def test_overrides_set_typed_values() -> None:
    config = load_config("tiny_cls", ["optim.lr=0.02", "model.options.local_cues=false", "data.normals=true"])
    assert config.optim.lr == 0.02
    assert config.model.options == {"local_cues": False}
    assert config.data.normals is True


def test_an_unknown_key_is_named() -> None:
    with pytest.raises(ConfigError, match="optim.learning_rate"):
        load_config("tiny_cls", ["optim.learning_rate=0.1"])


def test_a_wrong_type_is_named() -> None:
    with pytest.raises(ConfigError, match="optim.batch_size"):
        load_config("tiny_cls", ["optim.batch_size=many"])


@pytest.mark.parametrize(
    ("override", "key"),
    [("data.num_points=1000", "data.num_points"), ("data.test_area=7", "data.test_area"),
     ("task=detection", "task"), ("augment.rotate=w", "augment.rotate"), ("run.precision=fp8", "run.precision")],
)  # fmt: skip
def test_invalid_values_name_the_key(override: str, key: str) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config("tiny_cls", [override])


def test_an_override_without_a_value_is_refused() -> None:
    with pytest.raises(ConfigError, match="key=value"):
        load_config("tiny_cls", ["optim.lr"])


def test_an_unknown_config_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError, match="tiny_semseg"):
        load_config("tiny_detection")


def test_a_saved_config_reloads_to_the_same_config(tmp_path: Path) -> None:
    config = load_config("paper_semseg", ["data.test_area=3", "model.options.gate=identity", "run.seed=7"])
    save_config(config, tmp_path / "config.yaml")
    assert load_config(tmp_path / "config.yaml") == config
