"""The team's radio: range, latency, drops, the latest message kept."""

import numpy as np

from sarbot.core.transforms import Pose2D
from sarbot.mission.comms import Channel, Message


def _msg(sender: int, t: float) -> Message:
    return Message(sender, t, Pose2D(float(sender), 0.0, 0.0), None, None)


def test_in_range_messages_arrive_after_the_latency_and_the_newest_is_kept() -> None:
    ch = Channel(3, np.random.default_rng(0), range_m=5.0, latency_s=1.0)
    where = [(0.0, 0.0), (3.0, 0.0), (9.0, 0.0)]
    ch.broadcast(_msg(0, 0.0), where)
    ch.deliver(0.5)
    assert ch.inbox[1] == {}  # not yet
    ch.deliver(1.0)
    assert ch.inbox[1][0].sent_s == 0.0 and 0 not in ch.inbox[2]  # robot 2 is 9 m away: out of range
    ch.broadcast(_msg(0, 2.0), where)
    ch.deliver(3.0)
    assert ch.inbox[1][0].sent_s == 2.0
    assert ch.stats.out_of_range == 2 and ch.stats.delivered == 2 and ch.stats.sent == 4
    assert ch.in_touch[1][0] and not ch.in_touch[2][0]


def test_a_late_old_message_does_not_replace_a_newer_one() -> None:
    ch = Channel(2, np.random.default_rng(0))
    where = [(0.0, 0.0), (1.0, 0.0)]
    ch.broadcast(_msg(1, 5.0), where)
    ch.deliver(5.0)
    ch._queue.append((6.0, 0, _msg(1, 1.0)))  # a straggler sent long ago
    ch.deliver(6.0)
    assert ch.inbox[0][1].sent_s == 5.0


def test_drops_follow_the_seeded_generator() -> None:
    def run(seed: int) -> tuple[int, int]:
        ch = Channel(2, np.random.default_rng(seed), drop_prob=0.3)
        for k in range(1000):
            ch.broadcast(_msg(0, float(k)), [(0.0, 0.0), (1.0, 0.0)])
        return ch.stats.dropped, len(ch._queue)

    dropped, queued = run(4)
    assert 250 < dropped < 350 and dropped + queued == 1000
    assert run(4) == (dropped, queued) and run(5) != (dropped, queued)


def test_a_message_moved_into_another_frame_moves_its_goal_and_route() -> None:
    from sarbot.mission.team_frames import _moved

    m = Message(1, 0.0, Pose2D(1.0, 0.0, 0.0), (2.0, 0.0), None, route=((3.0, 0.0), (3.0, 1.0)))
    a_T_b = Pose2D(10.0, 0.0, np.pi / 2)  # B's origin at (10, 0) in A, turned a quarter
    moved = _moved(m, a_T_b)
    assert moved.goal_xy is not None
    np.testing.assert_allclose(moved.goal_xy, (10.0, 2.0), atol=1e-12)
    np.testing.assert_allclose(np.array(moved.route), [[10.0, 3.0], [9.0, 3.0]], atol=1e-12)
    assert _moved(Message(1, 0.0, Pose2D(0, 0, 0), None, None), a_T_b).route == ()
