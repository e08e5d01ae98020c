"""The router enforces locality: each actor reads and writes only its own (and neighbours') keys."""

import json
import threading
import time

import pytest
import zenoh

from evomas.bus.launcher import Launcher
from evomas.bus.routing.config import client_config

pytestmark = [pytest.mark.processes, pytest.mark.timeout(60)]


class Inbox:
    def __init__(self):
        self.keys: list[str] = []
        self.event = threading.Event()

    def __call__(self, sample):
        self.keys.append(str(sample.key_expr))
        self.event.set()


@pytest.fixture
def bus(run_id, recordings):
    topology = {"robot/3": [], "robot/4": [], "joint/A": ["joint/B"], "joint/B": []}
    with Launcher(run_id, topology, recordings, record=False) as launcher:
        sessions = {}

        def open_as(user, password=None, timeout_ms=0):
            pw = launcher.passwords[user] if password is None else password
            sessions[user] = zenoh.open(client_config(launcher.endpoint, user, pw, timeout_ms))
            return sessions[user]

        yield launcher, open_as
        for s in sessions.values():
            s.close()


def settle():
    time.sleep(0.3)  # declarations propagate through the router


def test_robot_cannot_read_another_robots_keys(bus):
    launcher, open_as = bus
    keys = launcher.keys
    r3, r4, world = open_as("robot-3"), open_as("robot-4"), open_as("world")
    spy, control = Inbox(), Inbox()
    r3.declare_subscriber(keys.act("robot/4"), spy)
    r3.declare_subscriber(keys.area("robot/4"), spy)
    world.declare_subscriber(keys.act("robot/4"), control)
    settle()
    r4.put(keys.act("robot/4"), b"x")
    assert control.event.wait(5), "the world must receive robot 4's action"
    time.sleep(0.2)
    assert spy.keys == []


def test_puts_outside_the_own_area_are_dropped(bus):
    launcher, open_as = bus
    keys = launcher.keys
    r3, r4, world = open_as("robot-3"), open_as("robot-4"), open_as("world")
    victim, observer = Inbox(), Inbox()
    r4.declare_subscriber(keys.sense("robot/4"), victim)
    world.declare_subscriber(keys.everything(), observer)
    settle()
    r3.put(keys.sense("robot/4"), b"forged")
    r3.put(keys.act("robot/4"), b"forged")
    r3.put(keys.alive("world"), b"forged")
    r3.put(keys.act("robot/3"), b"own")  # the positive control: this one passes
    assert observer.event.wait(5)
    time.sleep(0.2)
    assert observer.keys == [keys.act("robot/3")]
    assert victim.keys == []


def test_a_wide_wildcard_subscription_receives_nothing(bus):
    launcher, open_as = bus
    keys = launcher.keys
    r3, world = open_as("robot-3"), open_as("world")
    spy = Inbox()
    r3.declare_subscriber(keys.everything(), spy)
    settle()
    world.put(keys.sense("robot/3"), b"s")
    world.put(keys.sense("robot/4"), b"s")
    time.sleep(0.3)
    assert spy.keys == []


def test_neighbours_may_read_but_not_write(bus):
    launcher, open_as = bus
    keys = launcher.keys
    a, b, world = open_as("joint-A"), open_as("joint-B"), open_as("world")
    got, control = Inbox(), Inbox()
    a.declare_subscriber(keys.down("joint/B", "N"), got)
    world.declare_subscriber(keys.area("joint/B"), control)
    settle()
    b.put(keys.down("joint/B", "N"), b"frame")
    assert got.event.wait(5), "joint A reads its neighbour B"
    a.put(keys.down("joint/B", "N"), b"forged")
    b.put(keys.up("joint/B", "N"), b"last")
    deadline = time.monotonic() + 5
    while len(control.keys) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert control.keys == [keys.down("joint/B", "N"), keys.up("joint/B", "N")]


@pytest.mark.parametrize(("user", "password"), [("robot-3", "wrong"), ("nobody", "x"), ("robot-3", "")])
def test_bad_credentials_are_refused_quickly(bus, user, password):
    _, open_as = bus
    start = time.monotonic()
    with pytest.raises(zenoh.ZError):
        open_as(user, password)
    assert time.monotonic() - start < 1.0


def test_missing_credentials_are_refused(bus):
    launcher, _ = bus
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "client", "scouting": {"multicast": {"enabled": False}},
        "connect": {"endpoints": [launcher.endpoint.locator], "timeout_ms": {"client": 0}}}))
    with pytest.raises(zenoh.ZError):
        zenoh.open(conf).close()
