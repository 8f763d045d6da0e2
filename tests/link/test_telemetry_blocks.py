"""The standard telemetry blocks: they fit the firmware, they exist in its TOC, and the
recorder writes each of them with a schema their real samples validate against."""

from __future__ import annotations

import jsonschema
import orjson
from cflib.crazyflie.log import LogConfig

from groundstation.link.telemetry import TELEMETRY_BLOCKS
from groundstation.recording import FlightLog, Recorder


def test_every_block_fits_the_firmware_limits():
    assert all(b.size_bytes <= 26 for b in TELEMETRY_BLOCKS)
    assert len(TELEMETRY_BLOCKS) <= 16
    assert sum(len(b.variables) for b in TELEMETRY_BLOCKS) <= 128
    assert all(10 <= b.period_ms <= 2540 and b.period_ms % 10 == 0 for b in TELEMETRY_BLOCKS)


def test_every_variable_is_in_the_toc_with_its_type(lockstep):
    scf, _ = lockstep
    toc = scf.cf.log.toc
    for block in TELEMETRY_BLOCKS:
        for name, ctype in block.variables:
            group, var = name.split(".")
            element = toc.get_element(group, var)
            assert element is not None, name
            assert element.ctype == ctype, (name, element.ctype)


def test_samples_from_the_fake_are_recorded_and_validate(lockstep, tmp_path):
    scf, v = lockstep
    rec = Recorder(tmp_path, "telemetry")
    rec.start()
    configs = []
    for block in TELEMETRY_BLOCKS:
        rec.add_log_block(block.name, list(block.variables))
        lc = LogConfig(block.name, block.period_ms)
        for name, _ in block.variables:
            lc.add_variable(name)
        lc.data_received_cb.add_callback(
            lambda ts, data, conf: rec.record_log_block(conf.name, ts, data)
        )
        scf.cf.log.add_config(lc)
        lc.start()
        configs.append(lc)
    for _ in range(200):  # the blocks start through cflib's receive thread
        if all(lc.started for lc in configs):
            break
        v.advance(0.001)
    v.advance(1.0)
    path = rec.close()
    with FlightLog(path) as log:
        counts = log.message_counts()
        schemas = {ch.topic: orjson.loads(log.summary.schemas[ch.schema_id].data)
                   for ch in log.summary.channels.values()}
        for block in TELEMETRY_BLOCKS:
            topic = f"/cf/log/{block.name}"
            assert counts[topic] >= 1000 // block.period_ms - 2, topic
            for sample in log.messages(topic):
                jsonschema.validate(sample.data, schemas[topic])


def test_a_log_plan_is_recorded_through_the_same_recorder_api(lockstep, tmp_path):
    from groundstation.link.log_plan import plan_for

    scf, v = lockstep
    plan = plan_for(scf.cf)
    rec = Recorder(tmp_path, "plan")
    rec.start()
    configs = []
    for block, (lc, decode) in zip(plan.blocks, plan.log_configs(), strict=True):
        rec.add_log_block(block.name, block.record_variables())  # decoded: need names, SI-ish
        lc.data_received_cb.add_callback(
            lambda ts, data, conf, decode=decode: rec.record_log_block(conf.name, ts, decode(data))
        )
        scf.cf.log.add_config(lc)
        lc.start()
        configs.append(lc)
    for _ in range(200):
        if all(lc.started for lc in configs):
            break
        v.advance(0.001)
    v.advance(1.0)
    path = rec.close()
    with FlightLog(path) as log:
        counts = log.message_counts()
        schemas = {ch.topic: orjson.loads(log.summary.schemas[ch.schema_id].data)
                   for ch in log.summary.channels.values()}
        for block in plan.blocks:
            topic = f"/cf/log/{block.name}"
            assert counts[topic] >= 1000 // block.period_ms - 2, topic
            samples = list(log.messages(topic))
            for sample in samples:
                jsonschema.validate(sample.data, schemas[topic])
        first = next(iter(log.messages("/cf/log/p10_0"))).data
        assert set(first["stateEstimate"]) >= {"x", "y", "z", "roll", "pitch", "yaw"}
        assert abs(first["stateEstimate"]["z"]) < 0.1  # metres, not millimetres
