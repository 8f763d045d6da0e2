"""Simulated vehicles by id, so that cflib (which builds drivers itself, with no arguments)
finds the same vehicle again on reconnect, and tests can reach it through a sim-only API."""

from __future__ import annotations

import threading

from groundstation.sim.config import SimConfig, parse_sim_uri
from groundstation.sim.vehicle import SimVehicle

_lock = threading.Lock()
_vehicles: dict[str, tuple[SimVehicle, SimConfig]] = {}


def vehicle_for_uri(uri: str) -> SimVehicle:
    """The vehicle a ``sim://`` URI names; created on first use.

    Reconnecting with the same URI returns the same vehicle with its state (as a real drone
    keeps flying while the ground station restarts). A URI with a different configuration
    for the same id replaces the vehicle.
    """
    vehicle_id, config = parse_sim_uri(uri)
    with _lock:
        entry = _vehicles.get(vehicle_id)
        if entry is not None and entry[1] == config:
            return entry[0]
        if entry is not None:
            entry[0].stop_realtime()
        vehicle = SimVehicle(config, vehicle_id)
        _vehicles[vehicle_id] = (vehicle, config)
        return vehicle


def get_vehicle(uri_or_id: str) -> SimVehicle:
    """The existing vehicle for a ``sim://`` URI or a bare id; KeyError if none."""
    vehicle_id = parse_sim_uri(uri_or_id)[0] if uri_or_id.startswith("sim://") else uri_or_id
    with _lock:
        return _vehicles[vehicle_id][0]


def remove(uri_or_id: str) -> None:
    vehicle_id = parse_sim_uri(uri_or_id)[0] if uri_or_id.startswith("sim://") else uri_or_id
    with _lock:
        entry = _vehicles.pop(vehicle_id, None)
    if entry is not None:
        entry[0].stop_realtime()


def clear() -> None:
    with _lock:
        entries = list(_vehicles.values())
        _vehicles.clear()
    for vehicle, _ in entries:
        vehicle.stop_realtime()
