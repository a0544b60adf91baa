import dataclasses

import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadnav.config import Config, PlanningConfig, config_from_dict, dump_config, load_config
from quadnav.errors import InvalidConfig


def test_defaults_round_trip(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(dump_config())
    assert load_config(p) == Config()


def test_partial_override_keeps_other_defaults(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[planning]\nmode = 'paper'\nc = 2\n")
    cfg = load_config(p)
    assert cfg.planning.mode == "paper"
    assert cfg.planning.c == 2.0 and isinstance(cfg.planning.c, float)
    assert cfg.planning.a == PlanningConfig().a
    assert cfg.perception == Config().perception


def test_typo_key_is_named_with_file(tmp_path):
    p = tmp_path / "typo.toml"
    p.write_text("[planning]\nmdoe = 'paper'\n")
    with pytest.raises(InvalidConfig, match=r"typo\.toml.*planning\.mdoe.*unknown key"):
        load_config(p)


def test_unknown_section(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[plannnig]\nmode = 'paper'\n")
    with pytest.raises(InvalidConfig, match="plannnig"):
        load_config(p)


@pytest.mark.parametrize(
    "text, key",
    [
        ("[planning]\nmode = 'fastest'\n", "planning.mode"),
        ("[planning]\nmax_expansions = 1.5\n", "planning.max_expansions"),
        ("[planning]\nfootprint_check = 1\n", "planning.footprint_check"),
        ("[perception]\npan_angles_deg = 'wide'\n", "perception.pan_angles_deg"),
        ("[perception]\nheight_range_m = [0.1]\n", "perception.height_range_m"),
        ("planning = 3\n", "planning"),
    ],
)
def test_wrong_types_rejected(tmp_path, text, key):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InvalidConfig, match=key.replace(".", r"\.")):
        load_config(p)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(InvalidConfig, match="not found"):
        load_config(tmp_path / "nope.toml")
    p = tmp_path / "broken.toml"
    p.write_text("[planning\n")
    with pytest.raises(InvalidConfig, match="not valid TOML"):
        load_config(p)


def test_config_is_frozen():
    cfg = Config()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.planning.a = 3.0  # type: ignore[misc]


@given(a=st.floats(0, 100), mode=st.sampled_from(["additive", "paper", "paper_exact", "plain"]),
       pans=st.lists(st.floats(-80, 80), min_size=1, max_size=5))
def test_dump_load_round_trip_property(a, mode, pans):
    cfg = config_from_dict({"planning": {"a": a, "mode": mode}, "perception": {"pan_angles_deg": pans}})
    text = dump_config(cfg)
    import tomllib

    assert config_from_dict(tomllib.loads(text)) == cfg
