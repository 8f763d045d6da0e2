"""A log-block sample's messages (``ChannelEncoder.block_messages``): a topic one block
carries goes out with its sample; a topic two blocks carry waits for both parts."""

from __future__ import annotations

from groundstation.recording import topics as content
from groundstation.recording.encoder import ChannelEncoder, RecorderStats

BLOCKS = {"a": ["stateEstimate.x", "pm.vbat"], "b": ["stateEstimate.y"],
          "c": ["stabilizer.roll"]}


def _encoder() -> ChannelEncoder:
    routes = {name: (content.route(v), len(set(v))) for name, v in BLOCKS.items()}
    return ChannelEncoder(None, {}, {}, RecorderStats(), lambda: None, routes)  # type: ignore[arg-type]


def test_a_topic_of_one_block_goes_out_with_its_sample():
    enc = _encoder()
    out = enc.block_messages("c", 5, 10, {"stabilizer.roll": 1.5})
    assert out == [(content.topic_of("stabilizer.roll"), 5,
                    {"t_cf_ms": 10, "stabilizer": {"roll": 1.5}})]


def test_a_topic_of_two_blocks_waits_for_both_parts():
    enc = _encoder()
    est = content.topic_of("stateEstimate.x")
    first = enc.block_messages("a", 5, 10, {"stateEstimate.x": 1.0, "pm.vbat": 4.0})
    assert first == [(content.topic_of("pm.vbat"), 5, {"t_cf_ms": 10, "pm": {"vbat": 4.0}})]
    second = enc.block_messages("b", 7, 11, {"stateEstimate.y": 2.0})
    assert second == [(est, 7, {"t_cf_ms": 11, "stateEstimate": {"x": 1.0, "y": 2.0}})]
    # a block again before the other: what it had goes out, its new part waits
    enc.block_messages("a", 8, 12, {"stateEstimate.x": 3.0, "pm.vbat": 4.1})
    again = enc.block_messages("a", 9, 13, {"stateEstimate.x": 4.0, "pm.vbat": 4.2})
    assert (est, 8, {"t_cf_ms": 12, "stateEstimate": {"x": 3.0}}) in again
    assert enc.take_pending() == [(est, 9, {"t_cf_ms": 13, "stateEstimate": {"x": 4.0}})]
