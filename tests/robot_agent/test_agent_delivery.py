"""What the agent process hands its brain at a lockstep tick, whatever order the messages arrive in.

The process runs on a fake bus (team_runtime.bus.FakeBus) with a recording brain: scripted
clock, perception and mates' team-world messages go in, one batch at a time, in orders that a
real network can produce; the brain's record says which game state and which mates' messages
each step got.
"""

from __future__ import annotations

import argparse

import pytest

from robot_agent.process import MATE_WAIT_S, AgentProcess, add_arguments
from team_runtime import codec
from team_runtime import messages as M
from team_runtime.bus import FakeBus
from team_runtime.keys import Keys
from team_runtime.node import Node

FIELD = "delivery"
K = Keys(FIELD)
ME = ("blue", 1)


class RecordingBrain:
    """A brain that stands still and records, per step, the tick, the state and the mates' messages it got."""

    robot = None

    def __init__(self):
        self.steps: list[tuple[int, M.GameState, tuple]] = []
        self._got: list[tuple[int, int]] = []

    def step(self, p: M.Perception, state: M.GameState) -> M.Command:
        self.steps.append((p.tick, state, tuple(self._got)))
        self._got = []
        return M.Command(p.tick, p.team, p.number, 0.0, 0.0, 0.0, p.head_pan, p.head_nod, None)

    def receive(self, tw: M.TeamWorld) -> None:
        self._got.append((tw.tick, tw.number))

    def team_world(self, tick: int) -> M.TeamWorld:
        return M.TeamWorld(tick, *ME, M.Pose2D(0.0, 0.0, 0.0))

    def collided(self, sim_time: float) -> None:
        pass

    def reset(self) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.fixture
def agent():
    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["--field", FIELD, "--team", ME[0], "--number", str(ME[1])])
    a = AgentProcess(args, RecordingBrain(), None)
    a.node = Node("agent.test", field=FIELD, role="agent", bus=FakeBus(), install_signals=False)
    with a.node as node:
        a.declare(node)
        yield a


def clock(tick, state=M.GameState.PLAYING, agents=(ME, ("blue", 2), ("red", 1)), lockstep=True):
    c = M.Clock(tick, tick / 30, state, lockstep, tuple(M.RobotRef(t, n) for t, n in agents))
    return K.clock(), codec.encode(c)


def perception(tick, x=0.0):
    p = M.Perception(tick, tick / 30, *ME, 0.0, 0.0, 0.0, 0.0, 0.0, M.Pose2D(x, 0.0, 0.0))
    return K.perception(*ME), codec.encode(p)


def mate(tick, number):
    return K.team_world("blue", number), codec.encode(M.TeamWorld(tick, "blue", number, M.Pose2D(1.0, 0.0, 0.0)))


def commands(a):
    return [codec.decode(b).tick for b in a.node.bus.published_on(K.command(*ME))]


def test_a_step_gets_the_state_of_its_own_ticks_clock_even_when_the_perception_comes_first(agent):
    alone = (ME,)
    agent._handle_batch([perception(0)])
    assert agent.brain.steps == []
    agent._handle_batch([clock(0, M.GameState.INITIAL, alone)])
    agent._handle_batch([perception(1)])  # only the clock of the tick before it is here
    assert len(agent.brain.steps) == 1
    agent._handle_batch([clock(1, M.GameState.READY, alone)])
    assert [(t, s) for t, s, _ in agent.brain.steps] == [(0, M.GameState.INITIAL), (1, M.GameState.READY)]
    assert commands(agent) == [0, 1]


def test_a_mates_first_message_of_an_episode_is_waited_for_when_the_clock_names_the_mate(agent):
    agent._handle_batch([clock(0), perception(0)])
    agent._handle_batch([clock(1), perception(1)])  # blue/2's tick-0 message is still under way
    assert [t for t, _, _ in agent.brain.steps] == [0]
    agent._handle_batch([mate(0, 2)])
    assert agent.brain.steps[-1][0] == 1 and agent.brain.steps[-1][2] == ((0, 2),)
    assert commands(agent) == [0, 1]


def test_messages_of_a_mate_the_tick_did_not_wait_for_and_late_ones_are_dropped_and_counted(agent):
    agent._handle_batch([clock(0), perception(0)])
    agent._handle_batch([mate(0, 2), mate(0, 3)])  # blue/3 is not among tick 0's agents
    agent._handle_batch([clock(1), perception(1)])
    assert agent.brain.steps[-1][2] == ((0, 2),)
    agent._handle_batch([clock(2), perception(2), mate(0, 2)])  # a duplicate of tick 0, after tick 1
    assert agent.brain.steps[-1] == (2, M.GameState.PLAYING, ())
    assert agent.stats["team_worlds_dropped"] == 2


def test_without_a_roster_or_in_realtime_nothing_is_waited_for(agent):
    agent._handle_batch([clock(0, agents=()), perception(0)])
    agent._handle_batch([clock(1, agents=()), perception(1)])  # a field that names no agents: the old rule
    assert [t for t, _, _ in agent.brain.steps] == [0, 1]
    agent._handle_batch([clock(2, agents=(ME, ("blue", 2)), lockstep=False), perception(2)])
    agent._handle_batch([perception(3)])  # realtime: no clock of tick 3 needed
    assert [t for t, _, _ in agent.brain.steps] == [0, 1, 2, 3]
    assert agent.stats["no_clock"] == 1


def test_a_tick_whose_mate_never_answers_goes_on_after_the_wait(agent):
    agent._handle_batch([clock(0), perception(0)])
    agent._handle_batch([clock(1), perception(1)])
    assert len(agent.brain.steps) == 1
    agent._pending_since -= MATE_WAIT_S + 0.1  # as if the wait had run out
    agent._try_act()
    assert [t for t, _, _ in agent.brain.steps] == [0, 1]


def test_a_repeated_perception_does_not_restart_the_wait(agent):
    agent._handle_batch([clock(0), perception(0)])
    agent._handle_batch([clock(1), perception(1)])
    agent._pending_since -= MATE_WAIT_S + 0.1  # the wait has run out...
    agent._handle_batch([perception(1)])  # ...when the field sends the unanswered tick again
    assert [t for t, _, _ in agent.brain.steps] == [0, 1]


def test_a_mate_that_publishes_no_team_world_is_waited_for_once(agent):
    agent._handle_batch([clock(0), perception(0)])
    agent._handle_batch([clock(1), perception(1)])
    agent._pending_since -= MATE_WAIT_S + 0.1
    agent._try_act()
    for tick in (2, 3, 4):  # tick 4 follows the publishing tick 3: blue/2 is silent, not waited for
        agent._handle_batch([clock(tick), perception(tick)])
    assert [t for t, _, _ in agent.brain.steps] == [0, 1, 2, 3, 4]
    agent._handle_batch([mate(6, 2)])  # it publishes again: waited for from then on
    for tick in (5, 6, 7):
        agent._handle_batch([clock(tick), perception(tick)])
    assert [t for t, _, _ in agent.brain.steps] == [0, 1, 2, 3, 4, 5, 6, 7] and agent.brain.steps[-1][2] == ((6, 2),)
    agent._handle_batch([clock(8), perception(8), clock(9), perception(9)])
    agent._handle_batch([clock(10), perception(10)])  # blue/2's tick-9 message is missing: wait
    assert agent.brain.steps[-1][0] == 9


def test_a_reset_to_tick_0_after_tick_0_was_answered_is_a_new_episode_and_is_answered(agent):
    alone = (ME,)
    agent._handle_batch([clock(0, agents=alone), perception(0)])
    agent._handle_batch([clock(0, agents=alone), perception(0, x=1.0)])  # the driver reset instead of stepping tick 0
    assert [t for t, _, _ in agent.brain.steps] == [0, 0] and agent.stats["episodes"] == 1
    assert commands(agent) == [0, 0] and agent.stats["repeated"] == 0


def test_a_resent_tick_that_was_answered_gets_the_same_command_and_leaves_the_brain_alone(agent):
    alone = (ME,)
    agent._handle_batch([clock(0, agents=alone), perception(0)])
    agent._handle_batch([clock(1, agents=alone), perception(1)])
    agent._handle_batch([perception(1)])  # our answer was late: the field sends tick 1 again
    assert [t for t, _, _ in agent.brain.steps] == [0, 1]
    assert commands(agent) == [0, 1, 1] and agent.stats["repeated"] == 1 and "episodes" not in agent.stats
    sent = agent.node.bus.published_on(K.command(*ME))
    assert sent[-1] == sent[-2]


# ------------------------------------------------------------ perceptions that carry their clock (schema v3)


def own(tick, state=M.GameState.PLAYING, agents=(ME, ("blue", 2), ("red", 1)), lockstep=True, x=0.0):
    """A perception of ``tick`` with the tick's clock in it, as the field server publishes it."""
    c = M.Clock(tick, tick / 30, state, lockstep, tuple(M.RobotRef(t, n) for t, n in agents))
    p = M.Perception(tick, tick / 30, *ME, 0.0, 0.0, 0.0, 0.0, 0.0, M.Pose2D(x, 0.0, 0.0), (), c)
    return K.perception(*ME), codec.encode(p)


def subscribed_to_clock(a) -> bool:
    return any(expr == K.clock() for expr, _, owner in a.node.bus.network.subscribers if owner is a.node.bus)


def test_a_perception_that_carries_its_clock_is_stepped_on_with_that_clock_and_no_clock_message(agent):
    alone = (ME,)
    agent._handle_batch([own(0, M.GameState.READY, alone)])
    agent._handle_batch([own(1, M.GameState.PLAYING, alone)])
    assert [(t, s) for t, s, _ in agent.brain.steps] == [(0, M.GameState.READY), (1, M.GameState.PLAYING)]
    assert commands(agent) == [0, 1] and agent.stats["no_clock"] == 0


def test_the_clock_subscription_closes_once_perceptions_carry_their_clock_and_comes_back_without_it(agent):
    assert subscribed_to_clock(agent)
    agent._handle_batch([clock(0, agents=(ME,)), perception(0)])  # a field server that does not embed the clock
    assert subscribed_to_clock(agent)
    agent._handle_batch([own(1, agents=(ME,))])
    assert not subscribed_to_clock(agent)
    agent.node.bus.inject(K.clock(), clock(2, agents=(ME,))[1])  # a clock message is not taken any more
    assert all(key != K.clock() for key, _ in agent.node.drain())
    agent._handle_batch([perception(2)])  # the field server was replaced by one that does not embed it
    assert subscribed_to_clock(agent)
    agent._handle_batch([clock(2, agents=(ME,))])
    assert [t for t, _, _ in agent.brain.steps] == [0, 1, 2]


def test_the_embedded_clocks_roster_says_which_mates_a_tick_waits_for(agent):
    agent._handle_batch([own(0)])
    agent._handle_batch([own(1)])  # blue/2 is among tick 0's agents: its tick-0 message is waited for
    assert [t for t, _, _ in agent.brain.steps] == [0]
    agent._handle_batch([mate(0, 2)])
    assert agent.brain.steps[-1][:1] == (1,) and agent.brain.steps[-1][2] == ((0, 2),)
    agent._handle_batch([own(3, agents=(ME,)), mate(3, 2)])
    agent._handle_batch([own(4, agents=(ME,))])  # tick 3 waited for nobody but us: blue/2's message is dropped
    assert [t for t, _, _ in agent.brain.steps] == [0, 1, 3, 4] and agent.brain.steps[-1][2] == ()
    assert agent.stats["team_worlds_dropped"] == 1


def test_without_clock_messages_a_far_tick_is_adopted_only_when_the_next_perception_confirms_it(agent):
    alone = (ME,)
    agent._handle_batch([own(0, agents=alone)])
    far = 40  # beyond MAX_TICK_AHEAD of the last accepted tick
    for _ in range(3):  # one forged tick, sent again and again, never gets in
        agent._handle_batch([own(far, agents=alone)])
    assert [t for t, _, _ in agent.brain.steps] == [0] and agent.stats["dropped_tick_ahead"] == 3
    agent._handle_batch([own(far + 1, agents=alone)])  # the field's perceptions resume after a gap
    agent._handle_batch([own(far + 2, agents=alone)])
    assert [t for t, _, _ in agent.brain.steps] == [0, far + 1, far + 2]


def test_with_clock_messages_a_far_tick_stays_dropped_however_often_it_comes(agent):
    agent._handle_batch([clock(0, agents=(ME,)), perception(0)])
    for tick in (40, 41, 42):  # a forger cannot walk the agent ahead of the field's clock
        agent._handle_batch([perception(tick)])
    assert [t for t, _, _ in agent.brain.steps] == [0] and agent.stats["dropped_tick_ahead"] == 3


def test_a_perception_carrying_the_clock_of_another_tick_is_dropped_and_counted(agent, caplog):
    alone = (ME,)
    agent._handle_batch([own(0, agents=alone)])
    c = M.Clock(9000, 300.0, M.GameState.FINISHED, True, ())
    bad = M.Perception(1, 1 / 30, *ME, 0.0, 0.0, 0.0, 0.0, 0.0, M.Pose2D(0.0, 0.0, 0.0), (), c)
    agent._handle_batch([(K.perception(*ME), codec.encode(bad))])
    assert [t for t, _, _ in agent.brain.steps] == [0] and agent.stats["dropped_clock_mismatch"] == 1
    assert agent.state == M.GameState.PLAYING and agent._clock_tick == 0  # the foreign clock was not taken
    assert "carrying the clock of tick 9000" in caplog.text
    agent._handle_batch([own(1, agents=alone)])
    assert [t for t, _, _ in agent.brain.steps] == [0, 1]
