"""A node republishes every command its queryables answer (request and reply), so the recorder
and ``log rerun`` see goals, which travel as queries; plain reads of latched state are not
republished, nor are requests that do not decode."""

from __future__ import annotations

from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode, encode
from shared.msgs import NavGoal, NavGoalReply
from shared.node import Node


def test_commands_and_replies_are_republished_reads_are_not():
    net = InMemoryBus.Network()
    node, client = Node(InMemoryBus(net), "nav", "r1"), InMemoryBus(net)
    seen: list[tuple[str, bytes]] = []
    client.subscribe("liftnav/**", lambda k, p: seen.append((k, p)))
    goal_key = keys.nav_goal("r1")
    node.serve(
        goal_key,
        NavGoal,
        lambda k, g: NavGoalReply(goal_id=g.goal_id, accepted=True) if g else None,
    )
    node.serve(keys.robot_map("r1"), None, lambda k, _: b"map")
    goal = NavGoal(goal_id="g1", floor_id="2", x=1.0)
    replies = client.query(goal_key, goal)
    assert decode(replies[0][1], NavGoalReply).accepted
    assert client.query(keys.robot_map("r1")) == [(keys.robot_map("r1"), b"map")]
    client.query(goal_key, b"\x00not a goal")  # counted, unanswered, not republished
    assert [k for k, _ in seen] == [keys.served_request(goal_key), keys.served_reply(goal_key)]
    assert seen[0][1] == encode(goal)
    assert decode(seen[1][1], NavGoalReply) == NavGoalReply(goal_id="g1", accepted=True)
    assert node.stats.decode_errors[goal_key] == 1
