"""The flight's packed log blocks: the recorder writes each with a schema that the real
samples from the fake validate against, in SI units whatever was packed."""

from __future__ import annotations

import jsonschema
import orjson

from groundstation.recording import FlightLog, Recorder


def test_a_log_plan_is_recorded_through_the_same_recorder_api(lockstep, tmp_path):
    from groundstation.link.log_plan import plan_for

    scf, v = lockstep
    plan = plan_for(scf.cf)
    rec = Recorder(tmp_path, "plan")
    rec.start()
    configs = []
    block_topics = {}
    for block, (lc, decode) in zip(plan.blocks, plan.log_configs(), strict=True):
        # decoded: need names, SI-ish; written on the topics of their content
        block_topics[block.name] = rec.add_log_block(block.name, block.record_variables())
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
            for topic in block_topics[block.name]:
                assert counts[topic] >= 1000 // block.period_ms - 2, topic
                samples = list(log.messages(topic))
                for sample in samples:
                    jsonschema.validate(sample.data, schemas[topic])
        first = next(iter(log.messages("/cf/estimate"))).data
        assert set(first["stateEstimate"]) >= {"x", "y", "z", "roll", "pitch", "yaw"}
        assert abs(first["stateEstimate"]["z"]) < 0.1  # metres, not millimetres
