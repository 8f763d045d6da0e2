"""The ``controller:`` section: documented defaults, and errors that name the key path."""

from __future__ import annotations

import pytest

from controllers import VehicleModel, load_config, make_controller
from controllers.config import ConfigError, ControllerConfig, ControllerKind


def test_an_empty_section_gives_the_documented_defaults() -> None:
    cfg = load_config({})
    assert (cfg.channels["x"].rho, cfg.channels["x"].p, cfg.channels["x"].d) == (2.0, 3.5, 3.0)
    assert (cfg.channels["z"].rho, cfg.channels["z"].p) == (2.5, 4.0)
    assert (cfg.channels["z"].e_scale, cfg.channels["z"].e_dot_scale) == (0.3, 0.8)
    assert cfg.network.modification == "e-mod" and cfg.network.w_max == 3.0
    assert cfg.limits.max_tilt_deg == 25.0
    assert cfg.perch.mu == 0.5 and set(cfg.perch.channels) == {"theta", "z", "x"}
    assert cfg.pid.vel_z_ki == 15.0
    assert load_config(None) == cfg


def test_the_mission_example_section_loads() -> None:
    cfg = load_config({"type": "chnn", "channels": {"z": {"rho": 2.5, "p": 4, "d": 3}},
                       "limits": {"max_tilt_deg": 25}})
    assert isinstance(cfg, ControllerConfig)
    assert cfg.type == "chnn" and cfg.type is ControllerKind.CHNN
    assert cfg.channels["z"].p == 4.0 and isinstance(cfg.channels["z"].p, float)


def test_network_defaults_apply_to_every_channel_and_a_channel_key_wins() -> None:
    cfg = load_config({"network": {"modification": "sigma", "w_max": 4.0},
                       "channels": {"z": {"w_max": 1.0}}})
    assert cfg.channels["x"].network.modification == "sigma"
    assert cfg.channels["x"].network.w_max == 4.0
    assert cfg.channels["z"].network.w_max == 1.0
    assert cfg.perch.channels["z"].network.modification == "sigma"
    assert cfg.perch.channels["theta"].network.w_max == 60.0  # angle channel keeps its own


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"channels": {"z": {"rho": 0}}}, "controller.channels.z.rho must be > 0"),
        ({"channels": {"z": {"rho": -2.5}}}, "controller.channels.z.rho must be > 0"),
        ({"channels": {"z": {"rho": "fast"}}}, "controller.channels.z.rho must be a number"),
        ({"channels": {"z": {"rho": float("nan")}}}, "controller.channels.z.rho must be finite"),
        ({"channels": {"z": {"rhoo": 2}}}, "controller.channels.z.rhoo is not a known key"),
        ({"channels": {"w": {"rho": 2}}}, "controller.channels.w is not a known channel"),
        ({"channels": {"x": {"order": 2.5}}}, "controller.channels.x.order must be an integer"),
        ({"network": {"cross_terms": "yes"}},
         "controller.network.cross_terms must be true or false"),
        ({"network": {"modification": "l2"}},
         "controller.network.modification must be one of e-mod, sigma, none"),
        ({"limits": {"max_tilt_deg": 95}}, "controller.limits.max_tilt_deg must be < 90"),
        ({"perch": {"channels": {"theta": {"d": -1}}}},
         "controller.perch.channels.theta.d must be >= 0"),
        ({"perch": {"mu": -0.1}}, "controller.perch.mu must be >= 0"),
        ({"perch": {"contact_law": "stages"}}, "controller.perch.contact_law is not a known key"),
        ({"pid": {"vel_z_ki": None}}, "controller.pid.vel_z_ki must be a number"),
        ({"attitude": {"channels": {"roll": {"p": 0}}}},
         "controller.attitude.channels.roll.p must be > 0"),
        ({"gains": {}}, "controller.gains is not a known key"),
        ({"type": "lqr"}, "controller.type must be one of chnn, fl, pid"),
        ({"channels": ["x"]}, "controller.channels must be a mapping"),
    ],
)
def test_bad_values_raise_value_error_naming_the_key_path(section: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        load_config(section)


def test_a_minimum_thrust_above_the_cap_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"controller\.limits\.min_thrust_n must be < "):
        make_controller("fl", {"limits": {"min_thrust_n": 0.5}})


def test_make_controller_refuses_an_unknown_kind_and_the_kind_wins_over_type() -> None:
    with pytest.raises(ValueError, match="controller kind must be one of chnn, fl, pid"):
        make_controller("mpc")
    assert make_controller("pid", {"type": "chnn"}).name == "pid"
    assert make_controller("fl", None, VehicleModel(mass_kg=0.04)).name == "fl"


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"type": "chnn", "channels": {"z": {"rho": -1.0}}},
         "controller.channels.z.rho must be > 0, got -1.0"),
        ({"type": "chnn", "limits": {"max_tilt": 20}},
         "controller.limits.max_tilt is not a known key (expected one of: max_tilt_deg, "
         "max_tilt_rate_dps, min_thrust_n, max_thrust_n)"),
        ({"channels": {"z": {"rho": -1}}}, "controller.channels.z.rho must be > 0, got -1.0"),
        ({"channels": {"x": {"order": 0}}}, "controller.channels.x.order must be >= 1, got 0"),
        ({"type": 5}, "controller.type must be a string, got 5"),
        ({"network": {"w_max": float("inf")}}, "controller.network.w_max must be finite, got inf"),
        ({"limits": {1: 2}}, "controller.limits has a non-string key 1"),
        ({"channels": {"z": {"rho": True}}},
         "controller.channels.z.rho must be a number, got True"),
    ],
)
def test_the_messages_are_whole_and_start_with_the_key_path(section: dict, message: str) -> None:
    """The mission loader places a message in the file by the key path it starts with, and
    ``groundstation check`` prints it as it is."""
    with pytest.raises(ConfigError) as info:
        load_config(section)
    assert str(info.value) == message


def test_the_first_bad_key_as_written_is_the_one_reported() -> None:
    with pytest.raises(ValueError, match=r"^controller\.limits\.max_tilt_deg must be > 0"):
        load_config({"limits": {"min_thrust_n": 1.0, "max_tilt_deg": -1, "bogus": 1}})
    with pytest.raises(ValueError, match=r"^controller\.limits\.bogus is not a known key"):
        load_config({"limits": {"bogus": 1, "max_tilt_deg": -1}})


def test_a_config_is_frozen() -> None:
    cfg = load_config({})
    with pytest.raises(ValueError, match="frozen"):
        cfg.limits.max_tilt_deg = 10.0  # type: ignore[misc]
