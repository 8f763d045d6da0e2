"""Which Crazyflie to fly: the URI contract of docs/architecture.md, and the sim:// settings a
mission's ``world:`` section implies.

``--uri`` beats ``CFLIB_URI`` beats ``sim://`` (never a radio by accident). For ``sim://`` the
mission's world (profile, wall, friction, wind, seed) fills in whatever the URI leaves out, the
flight's ``--seed`` beats both, and ``--speed`` decides real time or lockstep.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING
from urllib.parse import parse_qsl, urlencode

if TYPE_CHECKING:  # the annotations only: `fly` resolves its URI before pydantic is loaded
    from groundstation.mission.model import World

DEFAULT_URI = "sim://"
SIM_SCHEME = "sim://"


def resolve_uri(cli_uri: str | None, environ: dict[str, str] | None = None) -> str:
    env = os.environ if environ is None else environ
    if cli_uri:
        return cli_uri
    return env.get("CFLIB_URI") or DEFAULT_URI


def is_sim(uri: str) -> bool:
    return uri.startswith(SIM_SCHEME)


def parse_speed(speed: str | float | int) -> float | None:
    """``1`` (or any factor) → that real-time factor; ``max``/``lockstep`` → None (lockstep)."""
    text = str(speed).strip().lower()
    if text in ("max", "lockstep"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--speed must be a number > 0 or 'max', got {speed!r}") from None
    if not value > 0.0:
        raise ValueError(f"--speed must be a number > 0 or 'max', got {speed!r}")
    return value


def world_settings(world: World) -> dict[str, str]:
    s: dict[str, str] = {"profile": world.profile, "seed": str(world.seed)}
    s["wall_x"] = "none" if world.wall_x_m is None else repr(float(world.wall_x_m))
    s["friction"] = str(world.friction)
    wx, wy, wz = world.wind_mps
    if any((wx, wy, wz)):
        s.update(wind_x=repr(wx), wind_y=repr(wy), wind_z=repr(wz))
    if world.gust_mps:
        s["gust"] = repr(world.gust_mps)
    return s


def sim_uri(uri: str, world: World, *, seed: int | None, speed: float | None,
            vehicle_id: str) -> str:
    """The full sim:// URI of one flight: a fresh vehicle id unless the URI names one."""
    body = uri[len(SIM_SCHEME):]
    ident, _, query = body.partition("?")
    settings = world_settings(world)
    settings.update(dict(parse_qsl(query, keep_blank_values=True)))
    if seed is not None:
        settings["seed"] = str(seed)
    if "speed" not in dict(parse_qsl(query)):
        settings["speed"] = "lockstep" if speed is None else repr(speed)
    return f"{SIM_SCHEME}{ident or vehicle_id}?{urlencode(settings)}"
