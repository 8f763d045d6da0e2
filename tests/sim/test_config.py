"""The simulator's settings: one set of flat keys for sim:// URIs, dicts and files, and the
error texts users see."""

from __future__ import annotations

import pydantic
import pytest

from groundstation.sim.config import KEYS, SimConfig, SimSettings, from_mapping, parse_sim_uri
from groundstation.sim.profiles import ProfileName


def test_keys_are_the_settings_fields_each_with_a_description():
    assert set(KEYS) == set(SimSettings.model_fields)
    assert all(KEYS.values())


def test_settings_are_frozen_and_reject_unknown_keys():
    s = SimSettings.parse({"seed": "3"})
    with pytest.raises(pydantic.ValidationError):
        s.seed = 4  # type: ignore[misc]
    with pytest.raises(ValueError, match=r"^sim config: unknown key 'sede'; known keys: "):
        SimSettings.parse({"sede": "3"})


@pytest.mark.parametrize(
    ("key", "text", "yaml_value"),
    [("wall_x", "1.2", "1.2"), ("friction", "plastic", "plastic"), ("motor", "2:0.7", "'2:0.7'"),
     ("speed", "lockstep", "lockstep"), ("tof_dropout", "1", "true"), ("seed", "0x10", "16")],
)
def test_a_key_means_the_same_in_a_uri_a_dict_and_a_file(tmp_path, key, text, yaml_value):
    path = tmp_path / "sim.yaml"
    path.write_text(f"{key}: {yaml_value}\n")
    from_uri = parse_sim_uri(f"sim://v?{key}={text}")[1]
    assert from_mapping({key: text}) == from_uri == from_mapping({"config": str(path)})


def test_keys_beside_a_config_file_go_on_top_of_it(tmp_path):
    path = tmp_path / "sim.yaml"
    path.write_text("profile: paper\nseed: 5\n")
    cfg = from_mapping({"config": str(path), "seed": "6"})
    assert cfg.profile.name == ProfileName.PAPER and cfg.seed == 6


def test_an_empty_mapping_is_the_defaults():
    cfg = from_mapping({})
    assert cfg == SimConfig() and not cfg.lockstep


def test_the_later_of_loss_and_loss_up_wins():
    up_last = from_mapping({"loss": "0.1", "loss_up": "0.3"}).faults
    loss_last = from_mapping({"loss_up": "0.3", "loss": "0.1"}).faults
    assert (up_last.uplink_loss, up_last.downlink_loss) == (0.3, 0.1)
    assert (loss_last.uplink_loss, loss_last.downlink_loss) == (0.1, 0.1)


@pytest.mark.parametrize(
    ("query", "text"),
    [
        ("mass_kg=0.3", "sim config: mass_kg 0.3 out of range 0.005..0.2"),
        ("noise_scale=-0.5", "sim config: noise_scale must be >= 0, got -0.5"),
        ("noise_scale=11", "sim config: noise_scale 11 out of range 0..10"),
        ("loss=2", "sim config: loss must be within 0..1, got 2"),
        ("gust=-1", "sim config: gust must be >= 0, got -1"),
        ("seed=1.5", "sim config: seed must be an integer, got '1.5'"),
        ("speed=0", "sim config: speed must be > 0, or lockstep"),
        ("wind_z=inf", "sim config: wind_z must be finite, got 'inf'"),
        ("flow_dropout=maybe", "sim config: flow_dropout must be 0/1 or true/false, got 'maybe'"),
        ("motor=x:1", "sim config: motor index must be an integer, got 'x'"),
        ("motor=5:0.5", "sim config: motor index must be 1..4 (0 for none), got 5"),
        ("profile=cf3", "unknown vehicle profile 'cf3'; known: cf21, paper"),
        ("friction=9", "friction coefficient 9.0 out of range 0..3"),
        ("wall_x=x&loss=2", "sim config: wall_x must be a number, got 'x'"),  # the first bad key
    ],
)
def test_bad_values_read_as_before(query, text):
    uri = f"sim://e?{query}"
    with pytest.raises(ValueError) as exc:
        parse_sim_uri(uri)
    assert str(exc.value) == f"sim URI {uri!r}: {text}"
