"""The stage vocabulary: its groups, and that a member is its string on the wire."""

import orjson

from controllers.stages import Phase, Stage


def test_the_wall_groups_partition_the_on_wall_stages() -> None:
    on_wall = {s for s in Stage if s.on_wall}
    assert on_wall == {s for s in Stage if s.rate_mode} | {s for s in Stage if s.angle_on_wall}
    assert not Stage.NONE.on_wall and not Stage.CLOSE_IN.on_wall
    assert Stage.CONTACT_PITCH.rate_mode and Stage.WALL_LEAVE.rate_mode
    assert not Stage.WALL_SETTLE.rate_mode


def test_members_are_recorded_as_their_text() -> None:
    assert orjson.dumps({"s": Stage.CONTACT_HOLD, "p": Phase.PERCH}) == (
        b'{"s":"contact-hold","p":"perch"}')
    assert Stage("wall-climb") is Stage.WALL_CLIMB


def test_the_facts_are_the_groups_and_plain_attributes() -> None:
    for s in Stage:
        assert s.rate_mode is (s in {Stage.CONTACT_PITCH, Stage.CONTACT_HOLD, Stage.WALL_LEAVE})
        assert s.angle_on_wall is (s in {Stage.WALL_SETTLE, Stage.WALL_CLIMB})
        assert s.on_wall is (s.rate_mode or s.angle_on_wall)
        assert Stage(str(s.value)).on_wall is s.on_wall
