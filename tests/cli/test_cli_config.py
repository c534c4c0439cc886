"""TOML config layers: defaults < --quick < --config < flags < --set; the written TOML reloads."""

from __future__ import annotations

from pathlib import Path

import pytest

from dexgrip.cli._common import build_layer
from dexgrip.cli.main import build_parser
from dexgrip.training.config import (
    QUICK,
    ConfigError,
    PipelineConfig,
    dump_toml,
    load_toml,
    parse_set,
    resolve,
    tomllib,
)


def _cfg(argv: list[str]) -> PipelineConfig:
    args = build_parser().parse_args(["run", *argv])
    extra = {"run": {"skills": args.skills}} if args.skills else None
    return resolve(build_layer(args, extra))


def test_defaults() -> None:
    cfg = resolve({})
    assert cfg == PipelineConfig()
    assert cfg.orient.eval_episodes == 1000 and cfg.skills == "learned"


def test_the_high_level_seed_follows_the_run_seed() -> None:
    """A hand-built config seeds the high level as the same config read from a file does."""
    from dataclasses import replace

    assert PipelineConfig(seed=3).orient.seed == 3
    assert PipelineConfig(seed=3) == resolve({"run": {"seed": 3}})
    assert replace(resolve({"run": {"seed": 3}}), seed=5).orient.seed == 5


def test_layers_in_order(tmp_path: Path) -> None:
    f = tmp_path / "c.toml"
    f.write_text("[run]\nseed = 4\n[orient]\nepisodes = 7\nalpha = 0.3\n[skill]\nepisodes = 9\n")
    cfg = _cfg(["--quick", "--config", str(f), "--episodes", "5", "--set", "orient.alpha=0.2"])
    assert cfg.seed == 4 and cfg.orient.seed == 4
    assert cfg.orient.episodes == 5  # flag beats file
    assert cfg.orient.alpha == 0.2  # --set beats all
    assert cfg.orient.eval_episodes == QUICK["orient"]["eval_episodes"]  # quick preset
    assert cfg.skill_config("lift").episodes == 9  # file beats quick
    assert cfg.skill_config("lift").seed == 4 and cfg.skill_config("lower").seed == 11


def test_per_skill_tables_and_no_action_budget() -> None:
    cfg = resolve({"skill": {"max_actions": 0, "lift": {"episodes": 3, "alpha": 0.5}}})
    assert cfg.skill_config("lift").episodes == 3
    assert cfg.skill_config("lift").max_actions is None
    assert cfg.skill_config("lower").episodes != 3
    assert resolve({}).skill_config("lower").max_actions == 20000


@pytest.mark.parametrize(
    "layer", [{"skill": {"time_budget_s": 90}}, {"skill": {"lift": {"time_budget_s": 0}}}]
)
def test_a_time_budget_names_its_replacement(layer: dict) -> None:
    with pytest.raises(ConfigError, match="time_budget_s' was replaced by 'skill.max_actions'"):
        resolve(layer)


def test_schedules_as_inline_tables() -> None:
    eps = {"type": "ExponentialDecay", "start": 0.3, "rate": 0.99, "minimum": 0.01}
    cfg = resolve({"skill": {"epsilon": eps}})
    assert cfg.skill_config("rotate_right").to_dict()["epsilon"] == eps


def test_dump_toml_round_trip() -> None:
    cfg = resolve(
        {
            "run": {"skills": "hand-coded", "seed": 3},
            "orient": {"epsilon": 0.2},
            "skill": {"epsilon": {"type": "Constant", "value": 0.1}, "lift": {"episodes": 2}},
        }
    )
    text = dump_toml(cfg.layer(), "header")
    assert resolve(tomllib.loads(text)) == cfg


def test_parse_set_values() -> None:
    layer = parse_set(["orient.alpha=0.3", "run.skills=hand-coded", "skill.lift.episodes=4"])
    assert layer == {
        "orient": {"alpha": 0.3},
        "run": {"skills": "hand-coded"},
        "skill": {"lift": {"episodes": 4}},
    }
    with pytest.raises(ConfigError, match="TABLE.KEY=VALUE"):
        parse_set(["alpha"])


@pytest.mark.parametrize(
    ("layer", "needle"),
    [
        ({"orient": {"alpah": 1}}, "orient.alpah"),
        ({"run": {"workers": 0}}, "run.workers"),
        ({"run": {"seed": "x"}}, "run.seed"),
        ({"orient": {"start": "top"}}, "orient.start"),
        ({"skill": {"trace": "nope"}}, "trace"),
        ({"skill": {"lift": 3}}, "skill.lift must be a table"),
        ({"orient": 3}, "orient must be a table"),
        ({"option": 3}, "option must be a table"),
        ({"option": {"max_step": 3}}, "option.max_step"),
    ],
)
def test_bad_layers_name_the_key(layer: dict, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.")) as exc:
        resolve(layer)
    assert "\n" not in str(exc.value)


def test_missing_and_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_toml(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("x = = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(bad)


def test_option_table(tmp_path: Path) -> None:
    import json

    from dexgrip.training.pipeline import freeze_options
    from dexgrip.training.run_folder import RunFolder

    cfg = resolve({"run": {"skills": "hand-coded"}, "option": {"max_steps": 24, "quantum": 4}})
    assert cfg.option == {"max_steps": 24, "quantum": 4}
    folder = RunFolder(tmp_path)
    opts = freeze_options(folder, cfg)
    assert {(o.max_steps, o.quantum) for o in opts} == {(24, 4)}
    manifest = json.loads((tmp_path / "options" / "manifest.json").read_text())
    assert {e["max_steps"] for e in manifest["options"]} == {24}
    with pytest.raises(ConfigError, match=r"option\.max_step"):
        resolve({"option": {"max_step": 3}})
    with pytest.raises(ConfigError, match=r"option\.stop_at_home"):
        resolve({"option": {"stop_at_home": "yes"}})
