"""The swarm over real robot processes and a real router: equal to the kernel, fault tolerant."""

import socket
from dataclasses import replace

import numpy as np
import pytest

from evomas.agents.swarm import robot_messages  # noqa: F401  (the test decodes telemetry)
from evomas.bus.keys import robot_name
from evomas.bus.routing.config import Endpoint
from evomas.experiments.runner import RunOptions, run_experiment
from evomas.experiments.swarm.swarm_cli import swarm_run
from evomas.experiments.swarm.swarm_kernel import KernelOptions, simulate
from evomas.world.clock import ClockSettings
from evomas.world.swarm.arena import ArenaParams
from evomas.world.swarm.swarm_actor import SwarmWorldSettings
from evomas.world.swarm.swarm_world import SwarmSettings

pytestmark = [pytest.mark.processes, pytest.mark.timeout(300)]
SETTINGS = SwarmSettings()


def swarm_specs(n, seed, ticks, settings=SETTINGS, until_converged=False, trace=None, **clock):
    """topology, world spec, robot specs of an n-robot run"""
    names = tuple(robot_name(i) for i in range(n))
    plan = swarm_run(SwarmWorldSettings(ClockSettings(names, max_ticks=ticks, **clock), n, seed, settings,
                                        until_converged, str(trace or "")))
    return plan.topology, plan.world, plan.robots


def test_lockstep_actor_run_equals_the_kernel(tmp_path):
    seed, ticks = 11, 3000
    topology, world, robots = swarm_specs(4, seed, ticks, trace=tmp_path / "trace.npz")
    result = run_experiment("swarm", topology, world, robots, RunOptions(recordings=tmp_path / "rec", progress=False))
    actors = np.load(tmp_path / "trace.npz")
    kernel = simulate(SETTINGS, [seed], 4, ticks, KernelOptions(trace=True))
    assert result.summary["ticks"] == ticks and actors["pos"].shape == (ticks, 4, 2)
    np.testing.assert_array_equal(actors["pos"], np.array(kernel.trace["pos"]))
    np.testing.assert_array_equal(actors["heading"], np.array(kernel.trace["heading"]))
    np.testing.assert_array_equal(actors["chrom"], np.array(kernel.trace["chrom"]))
    np.testing.assert_array_equal(actors["event"], np.array(kernel.trace["event"]))
    assert np.array(kernel.trace["event"]).any(), "the window must contain GA events to compare"
    assert result.recording is not None and result.recording.exists()


def test_a_lockstep_run_over_tls_equals_the_kernel(tmp_path):
    """The same run through a TLS router (a CA of the run's own, :mod:`evomas.bus.routing.tls`) as a Unix socket."""
    seed, ticks = 12, 1500
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    topology, world, robots = swarm_specs(3, seed, ticks, trace=tmp_path / "trace.npz")
    result = run_experiment("swarm", topology, world, robots, RunOptions(record=False, progress=False,
                                                                         recordings=tmp_path / "rec",
                                                                         listen=Endpoint.parse(f"tls/127.0.0.1:{port}")))
    actors, kernel = np.load(tmp_path / "trace.npz"), simulate(SETTINGS, [seed], 3, ticks, KernelOptions(trace=True))
    assert result.summary["ticks"] == ticks
    np.testing.assert_array_equal(actors["pos"], np.array(kernel.trace["pos"]))
    np.testing.assert_array_equal(actors["chrom"], np.array(kernel.trace["chrom"]))


@pytest.mark.parametrize("link", [{"ir_loss": 0.4}, {"ir_delay": 1}], ids=["lossy", "delayed"])
def test_a_lossy_or_slow_ir_link_is_the_same_in_the_actors_world_and_the_kernel(tmp_path, link):
    """``ArenaParams.ir_loss`` (keyed draws) and ``ir_delay`` (messages a cycle late, in the
    world's state): a lockstep run with either equals the kernel, and both change the run."""
    seed, ticks = 340, 2500  # crossovers in the window (seed 340 converges at 2027 without loss)
    lossy = replace(SETTINGS, arena=replace(SETTINGS.arena, **link))
    topology, world, robots = swarm_specs(4, seed, ticks, settings=lossy, trace=tmp_path / "trace.npz")
    run_experiment("swarm", topology, world, robots, RunOptions(record=False, progress=False,
                                                                recordings=tmp_path / "rec"))
    actors, kernel = np.load(tmp_path / "trace.npz"), simulate(lossy, [seed], 4, ticks, KernelOptions(trace=True))
    np.testing.assert_array_equal(actors["chrom"], np.array(kernel.trace["chrom"]))
    np.testing.assert_array_equal(actors["event"], np.array(kernel.trace["event"]))
    lossless = simulate(SETTINGS, [seed], 4, ticks, KernelOptions(trace=True))
    assert not np.array_equal(np.array(lossless.trace["event"]), np.array(kernel.trace["event"])), \
        "losing 40 % of the messages, or a cycle's delay, must change the handshakes"
    assert np.array(kernel.trace["event"]).any(), "handshakes must still happen to compare"


def test_a_robot_killed_mid_handshake_leaves_its_partner_whole(tmp_path, run_id):
    """Realtime at 50 ms per cycle so that a handshake lasts long enough to be cut."""
    import threading
    import time

    import zenoh

    from evomas.bus.codec import Decoder
    from evomas.bus.launcher import Launcher
    from evomas.bus.routing.config import client_config

    small = SwarmSettings(ArenaParams(width=1.0, height=1.0, n_obstacles=0), replace(SETTINGS.robot, refractory=10))
    topology, world, robots = swarm_specs(3, 5, 2000, small, mode="realtime", period_s=0.05)
    waiting = []
    seen = threading.Event()
    with Launcher(run_id, topology, tmp_path / "rec", record=False) as launcher:
        decode = Decoder(run_id)

        def on_telemetry(sample):
            msg = decode(sample.payload.to_bytes())
            if msg is not None and msg.body.partner >= 0 and msg.body.event == 0 and not seen.is_set():
                waiting.append((launcher.keys.name_of(str(sample.key_expr)), msg.body.partner, msg.tick,
                                msg.body.crossovers, msg.body.chrom.copy()))
                seen.set()

        with zenoh.open(client_config(launcher.endpoint, "launcher", launcher.passwords["launcher"])) as spy:
            spy.declare_subscriber(launcher.keys.all_leaves("robot", "telemetry"), on_telemetry)
            for spec in (world, *robots):
                launcher.spawn(spec)
            launcher.wait_alive(["world", *topology])
            assert seen.wait(60), "no handshake began"
            proposer, partner, tick, crossovers, chrom = waiting[0]
            killed_at = time.monotonic()
            launcher.kill(robot_name(partner))
            assert launcher.wait_for(lambda: any(e.kind == "dead" and e.name == robot_name(partner)
                                                 for e in launcher.events), 5)
            dead = next(e for e in launcher.events if e.kind == "dead" and e.name == robot_name(partner))
            assert dead.time - killed_at < 0.1
            time.sleep(0.5)  # ten cycles: past the handshake timeout
            final = []
            spy.declare_subscriber(launcher.keys.telemetry(proposer),
                                   lambda s: final.append(decode(s.payload.to_bytes())))
            assert launcher.wait_for(lambda: len(final) >= 2, 10)
            assert launcher.procs[proposer].poll() is None, "the partner's death must not kill the proposer"
    last = final[-1].body
    assert last.partner != partner  # no longer engaged with the dead robot
    assert last.crossovers - crossovers in (0, 1)
    if last.crossovers == crossovers and last.mutations == 0:
        np.testing.assert_array_equal(last.chrom, chrom)  # aborted: unchanged


def test_an_exact_kill_keeps_the_actor_run_equal_to_the_kernel(tmp_path):
    from evomas.experiments.runner import Kill

    seed, ticks, when = 11, 2500, 1200
    topology, world, robots = swarm_specs(4, seed, ticks, trace=tmp_path / "trace.npz")
    result = run_experiment("swarm", topology, world, robots, RunOptions(recordings=tmp_path / "rec", progress=False,
                                                                         kills=[Kill("robot/2", when)]))
    actors = np.load(tmp_path / "trace.npz")
    kernel = simulate(SETTINGS, [seed], 4, ticks, KernelOptions(trace=True, kills=[(0, 2, when)]))
    assert result.summary["dead"] == [[when, "robot/2"]]
    np.testing.assert_array_equal(actors["pos"], np.array(kernel.trace["pos"]))
    np.testing.assert_array_equal(actors["chrom"], np.array(kernel.trace["chrom"]))
    np.testing.assert_array_equal(actors["event"], np.array(kernel.trace["event"]))
    pos = np.array(kernel.trace["pos"])
    assert (pos[when:, 2] == pos[when, 2]).all()  # the dead robot is a stopped obstacle
    assert actors["event"][when:, 2].sum() == 0 and actors["event"][when:].any()  # the others evolve on


def test_a_converging_actor_run_sums_up_as_the_kernel(tmp_path):
    """Every figure of the run's summary is the kernel's (seed 340 converges after about 2000 cycles)."""
    seed, budget = 340, 6000
    topology, world, robots = swarm_specs(4, seed, budget, until_converged=True)
    options = RunOptions(recordings=tmp_path / "rec", progress=False)
    s = run_experiment("swarm", topology, world, robots, options).summary
    kernel = simulate(SETTINGS, [seed], 4, budget)
    assert kernel.converged[0] > 0 and s["converged_at"] == kernel.converged[0] == s["ticks"]
    assert (s["crossovers"], s["mutations"]) == (kernel.crossovers[0], kernel.mutations[0])
    assert s["policies"] == {robot_name(i): kernel.chrom[0, i].tolist() for i in range(4)}
    assert s["optimal"] == {robot_name(i): True for i in range(4)}
    assert s["dead"] == [] and s["dropped"] == {}


def test_chaos_with_restarts_keeps_the_actor_run_equal_to_the_kernel(tmp_path):
    """Kills drawn by the chaos schedule, each robot restarted 3 cycles later with a fresh
    brain (on-crash, at most 2 restarts a minute): the lockstep run equals the kernel given
    the same plan, and the summary accounts for every kill and restart."""
    from evomas.bus.supervision import RestartPolicy
    from evomas.experiments.faults import Chaos, FaultSettings, plan

    seed, ticks, n = 21, 1500, 3
    names = [robot_name(i) for i in range(n)]
    settings = FaultSettings(RestartPolicy("on-crash", 2, 60), chaos=Chaos(kill=1.2e-3), seed=seed, restart_delay=3)
    faults = plan(names, ticks, settings, 0.015, True)
    assert len(faults.kills) >= 4 and faults.restarts and faults.stayed_dead, faults  # the limit must bite
    topology, world, robots = swarm_specs(n, seed, ticks, trace=tmp_path / "trace.npz")
    result = run_experiment("swarm", topology, world, robots, RunOptions(recordings=tmp_path / "rec", progress=False,
                                                                         kills=faults.schedule()))
    index = {name: i for i, name in enumerate(names)}
    kernel = simulate(SETTINGS, [seed], n, ticks, KernelOptions(trace=True, kills=faults.kernel_kills(index),
                                                                restarts=faults.kernel_restarts(index)))
    s, actors = result.summary, np.load(tmp_path / "trace.npz")
    assert s["dead"] == [[k.tick, k.name] for k in faults.kills]
    assert s["restarted"] == [[r.tick, r.name] for r in faults.restarts] and s["held_s"] > 0
    assert (s["crossovers"], s["mutations"]) == (kernel.crossovers[0], kernel.mutations[0])  # over all lives
    for key in ("pos", "heading", "chrom", "event"):
        np.testing.assert_array_equal(actors[key], np.array(kernel.trace[key]), err_msg=key)
    r = faults.restarts[0]
    before = np.array(kernel.trace["chrom"])[r.tick - 1, index[r.name]]
    assert not np.array_equal(np.array(kernel.trace["chrom"])[r.tick, index[r.name]], before), "a fresh chromosome"


def test_under_the_realtime_clock_the_launcher_restarts_a_killed_robot_and_it_rejoins(tmp_path):
    """Realtime: no schedule of restarts; the launcher restarts the ended process itself
    (on-crash) and the world revives its slot when its token comes back."""
    from dataclasses import replace as swap

    from evomas.bus.supervision import RestartPolicy
    from evomas.experiments.runner import Kill

    # 1500 cycles of 15 ms: the restarted process has about 20 s to come back, room for a
    # Python start with zenoh and numpy on a busy machine
    topology, world, robots = swarm_specs(3, 7, 1500, mode="realtime")
    robots = [swap(r, restart=RestartPolicy("on-crash")) for r in robots]
    result = run_experiment("swarm", topology, world, robots, RunOptions(record=False, progress=False,
                                                                         recordings=tmp_path / "rec",
                                                                         kills=[Kill("robot/1", 100)]))
    s = result.summary
    assert [name for _, name in s["dead"]] == ["robot/1"] and [name for _, name in s["restarted"]] == ["robot/1"]
    assert s["restarted"][0][0] > s["dead"][0][0] and "robot/1" in s["optimal"]  # alive again at the end
    kinds = [e.kind for e in result.events if e.name == "robot/1" and e.kind in ("exited", "restarted")]
    assert kinds[:2] == ["exited", "restarted"] and "restarted" not in kinds[2:]  # then its end with the run


def test_a_stopped_robot_delays_its_tick_changes_nothing_and_the_recording_says_so(tmp_path):
    """A SIGSTOP of 0.4 s at cycle 300 (a chaos stop): the lockstep tick waits for it, the run
    still equals the kernel, and the recording's events name the tick and the robot."""
    from evomas.bus.recorder import read_texts
    from evomas.experiments.runner import Kill

    seed, ticks = 9, 800
    topology, world, robots = swarm_specs(3, seed, ticks, trace=tmp_path / "trace.npz")
    result = run_experiment("swarm", topology, world, robots, RunOptions(recordings=tmp_path / "rec", progress=False,
                                                                         kills=[Kill("robot/1", 300, "stop", 0.4)]))
    kernel = simulate(SETTINGS, [seed], 3, ticks, KernelOptions(trace=True))
    np.testing.assert_array_equal(np.load(tmp_path / "trace.npz")["pos"], np.array(kernel.trace["pos"]))
    slow = [t for t in read_texts(result.recording) if "waited" in t]
    assert result.summary["slow_ticks"] == len(slow) >= 1 and result.summary["dead"] == []
    assert any("robot/1" in t for t in slow), slow


def test_under_the_each_reading_the_actors_stop_when_the_kernel_does(tmp_path):
    """Seed 348, 3 robots, p_min 0.003: an optimal robot loses its optimum before the last one
    finds one, so only the ``each`` reading has converged by then (the kernel's own test)."""
    seed, budget = 348, 12_000
    each = SwarmSettings(robot=replace(SETTINGS.robot, p_min=0.003), stop_rule="each")
    topology, world, robots = swarm_specs(3, seed, budget, settings=each, until_converged=True)
    s = run_experiment("swarm", topology, world, robots, RunOptions(record=False, recordings=tmp_path / "rec",
                                                                    progress=False)).summary
    kernel = simulate(each, [seed], 3, budget)
    assert kernel.converged[0] > 0 and s["converged_at"] == kernel.converged[0] == s["ticks"]
    assert (s["crossovers"], s["mutations"]) == (kernel.crossovers[0], kernel.mutations[0])
