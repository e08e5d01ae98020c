"""Physics and sensing of the swarm arena, without any network."""

from dataclasses import replace

import numpy as np
import pytest

from evomas.agents.swarm.rule import Messages
from evomas.agents.swarm.tables import STOPPED, Action, State
from evomas.world.swarm import arena as A
from evomas.world.swarm.swarm_world import delayed, deliver, first_observation, initial_state, world_tick

P = A.ArenaParams(miss_rate=0.0)  # geometry first; the missed echoes have their own test
EMPTY = A.Arena(np.zeros((0, 2)), np.zeros(0))


def one(x, y, heading):
    return np.array([[[x, y]]], float), np.array([[heading]], float), np.ones((1, 1), bool)


def state_of(arena, x, y, heading, others=()):
    pos = np.array([[[x, y], *others]], float)
    head = np.zeros((1, len(pos[0])))
    head[0, 0] = heading
    state, _, _ = A.sense(P, arena, pos, head, np.ones((1, len(pos[0])), bool))
    return state[0, 0]


def test_free_space_reads_no_obstacle():
    assert state_of(EMPTY, 2.4, 1.8, 0.3) == State.NO_OBSTACLE


@pytest.mark.parametrize(("bearing_deg", "expected"), [
    (0, State.FRONT_OBSTACLE), (10, State.FRONT_OBSTACLE), (-10, State.FRONT_OBSTACLE),
    (50, State.LEFT_OBSTACLE), (75, State.LEFT_OBSTACLE), (-50, State.RIGHT_OBSTACLE), (-75, State.RIGHT_OBSTACLE),
    (120, State.NO_OBSTACLE), (180, State.NO_OBSTACLE)])
def test_an_obstacle_at_a_bearing_gives_the_state_of_its_sector(bearing_deg, expected):
    r_obs, gap = 0.1, 0.05
    d = P.robot_radius + r_obs + gap
    b = np.radians(bearing_deg)
    arena = A.Arena(np.array([[2.0 + d * np.cos(b), 1.8 + d * np.sin(b)]]), np.array([r_obs]))
    assert state_of(arena, 2.0, 1.8, 0.0) == expected


def test_obstacles_on_both_sides_read_front():
    d = P.robot_radius + 0.1 + 0.05
    b = np.radians(50)
    arena = A.Arena(np.array([[2 + d * np.cos(b), 1.8 + d * np.sin(b)], [2 + d * np.cos(b), 1.8 - d * np.sin(b)]]),
                    np.array([0.1, 0.1]))
    assert state_of(arena, 2.0, 1.8, 0.0) == State.FRONT_OBSTACLE


def test_another_robot_is_an_obstacle():
    ahead = (2.0 + 2 * P.robot_radius + 0.05, 1.8)
    assert state_of(EMPTY, 2.0, 1.8, 0.0, [ahead]) == State.FRONT_OBSTACLE
    behind = (2.0 - 2 * P.robot_radius - 0.05, 1.8)
    assert state_of(EMPTY, 2.0, 1.8, 0.0, [behind]) == State.NO_OBSTACLE


def test_a_robot_pressed_against_a_wall_is_jammed_and_stays_put():
    pos, head, solid = one(P.width - P.robot_radius - 0.001, 1.8, 0.2)
    state, jammed, _ = A.sense(P, EMPTY, pos, head, solid)
    assert state[0, 0] == State.JAMMED and jammed[0, 0]
    for action in (Action.FORWARD, Action.TURN_LEFT, Action.TURN_RIGHT):
        new_pos, new_head, fwd = A.move(P, EMPTY, pos, head, solid, np.array([[action]]), jammed)
        np.testing.assert_array_equal(new_pos, pos)
        np.testing.assert_array_equal(new_head, head)
        assert fwd[0, 0] == 0.0
    new_pos, _, fwd = A.move(P, EMPTY, pos, head, solid, np.array([[Action.BACKWARD]]), jammed)
    assert fwd[0, 0] == pytest.approx(-P.step) and new_pos[0, 0, 0] < pos[0, 0, 0]


def test_encoders_report_the_forward_distance_of_the_cycle():
    pos, head, solid = one(2.0, 1.8, 0.7)
    no_jam = np.zeros((1, 1), bool)
    expected = {Action.FORWARD: P.step, Action.BACKWARD: -P.step, Action.TURN_LEFT: 0.0, Action.TURN_RIGHT: 0.0}
    for action, dist in expected.items():
        new_pos, new_head, fwd = A.move(P, EMPTY, pos, head, solid, np.array([[action]]), no_jam)
        assert fwd[0, 0] == pytest.approx(dist)
        assert np.hypot(*(new_pos - pos)[0, 0]) == pytest.approx(abs(dist))
    _, turned, _ = A.move(P, EMPTY, pos, head, solid, np.array([[Action.TURN_LEFT]]), no_jam)
    assert turned[0, 0] - head[0, 0] == pytest.approx(P.turn_step)


def test_no_body_ever_overlaps_another_under_random_actions():
    arena = A.make_arena(P, 3)
    seeds, n = np.arange(3), 25
    s = initial_state(P, arena, seeds, n, np.ones((3, n), bool))
    obs = first_observation(P, arena, s, seeds)
    rng = np.random.default_rng(0)
    r = P.robot_radius
    for t in range(1500):
        s, obs = world_tick(P, arena, s, rng.integers(0, 4, (3, n)), Messages.empty((3, n)), seeds, t)
        d = np.sqrt(((s.pos[:, :, None] - s.pos[:, None]) ** 2).sum(-1)) + np.eye(n)[None] * 10
        assert d.min() >= 2 * r - 1e-12
        d_obs = np.sqrt(((s.pos[:, :, None] - arena.centers[None, None]) ** 2).sum(-1)) - arena.radii
        assert d_obs.min() >= r - 1e-12
        assert (s.pos[..., 0] >= r).all() and (s.pos[..., 0] <= P.width - r).all()
        assert (s.pos[..., 1] >= r).all() and (s.pos[..., 1] <= P.height - r).all()


def composed_tick(params, arena, s, actions, outbox, seeds, tick, dead_mode):
    """world_tick as its parts, each called on its own: the reference the one-call tick must
    equal. The bodies execute: a talking robot its own action, a broken one its last, any other none."""
    silent = np.where(s.solid & (dead_mode == "broken"), s.last_action, STOPPED)
    pos, heading, forward = A.move(params, arena, s.pos, s.heading, s.solid, np.where(s.talking, actions, silent),
                                   s.jammed)
    ids = np.arange(s.pos.shape[1])[None]
    state, jammed, rays = A.sense(params, arena, pos, heading, s.solid, (np.asarray(seeds)[:, None], ids, tick + 1),
                                  s.solid | s.talking)
    links = A.ir_links(params, arena, pos, s.talking)
    inbox = deliver(outbox, links, params.ir_loss, seeds, tick + 1)
    near = np.zeros(s.solid.shape, np.int64)
    np.add.at(near, (links.b, links.receiver), 1)
    return (pos, heading, np.where(s.talking, actions, s.last_action), jammed), (state, forward, rays, near, *inbox)


@pytest.mark.parametrize("dead_mode", ["obstacle", "broken", "removed"])
def test_the_one_call_tick_equals_its_parts_composed(dead_mode):
    """Three runs on their own clocks, dead and broken bodies, noisy sensing, lossy IR, and
    outboxes of random messages: every array of the new state and observation is equal."""
    params = A.ArenaParams(sense_noise=0.1, ir_loss=0.3)
    arena, seeds, n = A.make_arena(params, 1), np.array([5, 6, 7], np.uint64), 12
    s = initial_state(params, arena, seeds, n, np.ones((3, n), bool))
    rng = np.random.default_rng(dead_mode.encode()[0])
    tick = np.array([[0], [40], [7]])
    for t in range(60):
        dead = rng.random((3, n)) < 0.2
        s = replace(s, solid=s.solid & ~(dead & (dead_mode == "removed")), talking=s.talking & ~dead)
        box = Messages(rng.integers(0, 4, (3, n)), np.tile(np.arange(n), (3, 1)), rng.integers(-1, n, (3, n)),
                       rng.random((3, n)), rng.integers(0, 4, (3, n, 5)))
        actions = rng.integers(0, 4, (3, n))
        body, seen = composed_tick(params, arena, s, actions, box, seeds, tick + t, dead_mode)
        s, obs = world_tick(params, arena, s, actions, box, seeds, tick + t, dead_mode)
        for want, got in zip((*body, *seen), (s.pos, s.heading, s.last_action, s.jammed, obs.state, obs.forward,
                                              obs.rays, obs.neighbours, *obs.inbox), strict=True):
            np.testing.assert_array_equal(got, want)


def linked(arena, pos, talking):
    """{(receiver, sender)} of run 0's IR links."""
    links = A.ir_links(P, arena, pos, talking)
    return {(int(r), int(s)) for b, r, s in zip(links.b, links.receiver, links.sender, strict=True) if b == 0}


def test_ir_messages_need_range_and_line_of_sight():
    pos = np.array([[[1.0, 1.8], [1.4, 1.8], [1.85, 1.8]]])
    talking = np.ones((1, 3), bool)
    assert linked(EMPTY, pos, talking) == {(0, 1), (1, 0), (1, 2), (2, 1)}  # 0 and 2 are 0.85 m apart
    wall = A.Arena(np.array([[1.2, 1.8]]), np.array([0.05]))
    assert linked(wall, pos, talking) == {(1, 2), (2, 1)}
    assert linked(EMPTY, pos, np.array([[True, False, True]])) == set()


def test_inbox_holds_only_the_messages_sent_over_links():
    box = Messages.empty((1, 4))
    box.kind[0] = [1, 0, 2, 1]  # robot 1 sends nothing
    box.src[0] = [0, 1, 2, 3]
    links = A.Links(np.zeros(6, int), np.array([0, 0, 0, 1, 2, 3]), np.array([1, 2, 3, 0, 0, 0]))
    inbox = deliver(box, links)
    assert inbox.kind.shape == (1, 4, 2)  # the most any robot gets: robot 0, from 2 and 3
    assert sorted(inbox.src[0, 0][inbox.kind[0, 0] != 0]) == [2, 3]
    assert [list(inbox.src[0, r][inbox.kind[0, r] != 0]) for r in (1, 2, 3)] == [[0], [0], [0]]


def test_a_delayed_message_arrives_d_ticks_later_and_in_order():
    """``ir_delay`` = 2: what is sent at tick t arrives with the sensing of t + 3, not t + 1."""
    flight, got = Messages.empty((1, 2, 2, 1)), []
    for t in range(6):
        sent = Messages.empty((1, 2, 1 + (t == 3)))  # a wider inbox at t = 3: padding must follow
        sent.kind[0, 0, 0], sent.src[0, 0, 0] = 1, t
        if t == 3:
            sent.kind[0, 0, 1], sent.src[0, 0, 1] = 1, 10 + t
        now, flight = delayed(flight, sent)
        got.append(sorted(now.src[0, 0][now.kind[0, 0] != 0].tolist()))
        assert flight.kind.shape[2] == 2 and not now.kind[0, 1].any()  # robot 1 gets nothing
    assert got == [[], [], [0], [1], [2], [3, 13]]


def test_arena_and_placement_are_seeded_and_free():
    a1, a2 = A.make_arena(P, 5), A.make_arena(P, 5)
    np.testing.assert_array_equal(a1.centers, a2.centers)
    assert len(a1.radii) == P.n_obstacles
    pos, _ = A.place_robots(P, a1, 9, range(30))
    d = np.sqrt(((pos[:, None] - pos[None]) ** 2).sum(-1)) + np.eye(30)
    assert d.min() >= 2 * P.robot_radius


def test_sensor_noise_is_keyed_and_bounded():
    noisy = A.ArenaParams(sense_noise=0.5)
    pos = np.stack([np.linspace(0.3, 4.5, 200), np.full(200, 1.8)], -1)[None]
    head, solid = np.zeros((1, 200)), np.zeros((1, 200), bool)
    a, _, _ = A.sense(noisy, EMPTY, pos, head, solid, (1, np.arange(200), 7))
    b, _, _ = A.sense(noisy, EMPTY, pos, head, solid, (1, np.arange(200), 7))
    np.testing.assert_array_equal(a, b)
    assert 0.2 < (a != State.NO_OBSTACLE).mean() < 0.6 and a.max() <= State.JAMMED


def test_missed_echoes_read_no_obstacle_but_contact_still_jams():
    lossy = A.ArenaParams(miss_rate=0.6)
    n = 4000
    ahead = np.stack([np.full(n, 2.0), np.full(n, 1.8)], -1)[None]
    arena = A.Arena(np.array([[2.0 + P.robot_radius + 0.1 + 0.05, 1.8]]), np.array([0.1]))
    state, _, _ = A.sense(lossy, arena, ahead, np.zeros((1, n)), np.zeros((1, n), bool), (3, np.arange(n), 0))
    assert set(np.unique(state)) == {State.NO_OBSTACLE, State.FRONT_OBSTACLE}
    assert (state == State.NO_OBSTACLE).mean() == pytest.approx(0.6, abs=0.03)
    touching = np.array([[[P.width - P.robot_radius - 0.001, 1.8]]])
    jam, _, _ = A.sense(lossy, A.Arena(np.zeros((0, 2)), np.zeros(0)), touching, np.zeros((1, 1)),
                        np.ones((1, 1), bool))
    assert jam[0, 0] == State.JAMMED


def test_a_pivot_turn_advances_at_half_speed_and_turns_at_half_the_spin_rate():
    pivot = A.ArenaParams(miss_rate=0.0, inner_wheel=0.0)
    pos, head, solid = one(2.0, 1.8, 0.0)
    new_pos, new_head, fwd = A.move(pivot, EMPTY, pos, head, solid, np.array([[Action.TURN_LEFT]]),
                                    np.zeros((1, 1), bool))
    assert fwd[0, 0] == pytest.approx(P.step / 2) and new_pos[0, 0, 0] == pytest.approx(2.0 + P.step / 2)
    assert new_head[0, 0] == pytest.approx(P.turn_step / 2) == pytest.approx(pivot.turn_step)


def test_the_explored_map_marks_the_cell_under_each_present_robot_clipped_to_the_map():
    params = A.ArenaParams()
    rows, cols = A.map_shape(params)
    pos = np.array([[0.0, 0.0], [params.width, params.height], [-0.3, 1.0], [1.234, 2.345], [2.0, 9.0]])
    present = np.array([True, True, True, True, False])
    before = np.zeros((rows, cols), bool)
    before[0, cols - 1] = True
    marked = A.mark_explored(params, before, pos, present)
    expected = before.copy()
    for (x, y), here in zip(pos, present, strict=True):
        if here:
            cell = params.map_cell
            expected[np.clip(int(y / cell), 0, rows - 1), np.clip(int(x / cell), 0, cols - 1)] = True
    np.testing.assert_array_equal(marked, expected)
    assert marked.sum() == 5 and not before[0, 0]  # four robots, one cell already set; the input is kept
