"""The command line: one-line errors with exit code 2, nothing half-written; a real demo run."""

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from tests.conftest import group_alive

pytestmark = [pytest.mark.processes, pytest.mark.timeout(120)]


def evomas(*args, cwd):
    return subprocess.run([sys.executable, "-m", "evomas.experiments.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=100)


@pytest.mark.parametrize("args", [
    ["demo", "--ticks", "0"],
    ["demo", "--ticks", "many"],
    ["demo", "--kill", "demo/0"],
    ["demo", "--kill", "demo/9@10"],
    ["demo", "--clock", "sometimes"],
    ["demo", "--listen", "udp/1.2.3.4:5"],
    ["demo", "--period-ms", "-1"],
    ["demo", "--connect-viewer", "rerun+http://127.0.0.1:1/proxy"],
    ["demo", "--connect-viewer", "http://nowhere"],
    ["demo", "--view", "--serve-web"],
    ["nosuchcommand"],
    ["inspect", "missing.rrd"],
    ["kill", "robot/*"],
    ["kill", "demo/0"],
    ["actor", "demo", "--run", "a/b", "--connect", "tcp/h:1", "--credentials", "c"],
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, args):
    done = evomas(*args, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("evomas: error:"), done.stderr
    assert list(tmp_path.iterdir()) in ([], [tmp_path / "recordings"])
    if (tmp_path / "recordings").exists():
        assert list((tmp_path / "recordings").iterdir()) == []


def test_demo_run_then_inspect(tmp_path):
    done = evomas("demo", "--actors", "3", "--ticks", "120", "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "0 mismatches" in done.stdout and "360 answers" in done.stdout
    rrd, resolved = sorted((tmp_path / "recordings").iterdir())
    assert (rrd.suffix, resolved.name) == (".rrd", rrd.stem + ".toml")  # the run's resolved experiment file
    shown = evomas("inspect", str(rrd), cwd=tmp_path)
    assert shown.returncode == 0
    assert "ticks: 0 .. 119" in shown.stdout
    assert "/demo/2/total  rows=120" in shown.stdout


def free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_run_streams_into_a_viewer_that_then_dies_and_keeps_its_file(tmp_path):
    port = free_port()
    server = subprocess.Popen([sys.executable, "-m", "rerun_cli", "--serve-grpc", "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60  # a fresh venv's first viewer can take a while to serve
        while evomas("demo", "--ticks", "5", "--no-record", "--no-progress", "--connect-viewer",
                     f"rerun+http://127.0.0.1:{port}/proxy", cwd=tmp_path).returncode != 0:
            assert time.monotonic() < deadline, "the rerun server did not start"
            time.sleep(0.3)
        run = subprocess.Popen([sys.executable, "-m", "evomas.experiments.cli", "demo", "--ticks", "1500",
                                "--no-progress", "--connect-viewer", f"rerun+http://127.0.0.1:{port}/proxy"],
                               cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while not list((tmp_path / "recordings").glob("demo-*/logs")):  # past its check of the viewer
            assert time.monotonic() < deadline and run.poll() is None, run.stderr.read() if run.poll() else "no run"
            time.sleep(0.1)
        time.sleep(1)
    finally:
        os.killpg(server.pid, signal.SIGKILL)  # the viewer dies during the run
        server.wait(10)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    (rrd,) = (tmp_path / "recordings").glob("*.rrd")
    verify = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "verify", str(rrd)], capture_output=True,
                            text=True, timeout=60)
    assert verify.returncode == 0, verify.stderr


def test_demo_with_a_scheduled_kill_finishes(tmp_path):
    done = evomas("demo", "--ticks", "400", "--kill", "demo/1@100", "--no-progress", "--no-record",
                  cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    answers = int(done.stdout.split(" answers")[0].rsplit(" ", 1)[1])
    assert 400 + 100 <= answers < 800


@pytest.mark.parametrize("args", [
    ["swarm", "--robots", "0"],
    ["swarm", "--kill", "robot/9@10"],
    ["swarm", "--join", "x@5"],
    ["swarm", "--dead", "zombie"],
    ["swarm", "--obstacles", "99"],
    ["sweep", "--robots", "5-2"],
    ["sweep", "--runs", "0"],
    ["landscape", "--arena", "miss=0"],
    ["landscape", "--arena", "miss_rate=low"],
    ["sweep", "--arena", "inner_wheel=1.5"],
    ["swarm", "--arena", "side_range=-0.1"],
    ["swarm", "--arena", "ir_delay=0.5"],
    ["swarm", "--restart", "sometimes"],
    ["swarm", "--restart-intensity", "5"],
    ["swarm", "--chaos", "kill=2"],
    ["swarm", "--chaos", "explode=0.1"],
    ["swarm", "--chaos", "kill=1e-3,every=50"],
    ["swarm", "--chaos", "stop=1e-3,stop_ms=5000"],  # a lockstep stop longer than the deadline
    ["swarm", "--routers", "2", "--listen", "tcp/127.0.0.1:7447"],
    ["humanoid", "reach", "--link-loss", "1.5"],
    ["humanoid", "reach", "--link-delay", "1", "--clock", "realtime"],
])
def test_bad_swarm_arguments_give_one_line_and_exit_2(tmp_path, args):
    test_bad_arguments_give_one_line_and_exit_2(tmp_path, args)


def test_swarm_survives_a_kill_and_a_join_and_records_them(tmp_path):
    done = evomas("swarm", "--robots", "3", "--ticks", "2500", "--no-until-converged", "--kill", "robot/1@800",
                  "--join", "1@1200", "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    # both exact under lockstep: the world holds for the kill and for the joiner's start-up
    assert "robot/1 died at cycle 800" in done.stdout and "robot/3 joined at cycle 1200" in done.stdout, done.stdout
    assert "2500 cycles" in done.stdout
    (rrd,) = (tmp_path / "recordings").glob("*.rrd")
    shown = evomas("inspect", str(rrd), cwd=tmp_path).stdout
    for entity in ("/arena/robots", "/arena/trails", "/events", "/fraction_optimal", "/fitness/robot/3", "/explored"):
        assert entity in shown, shown
    assert "views: arena (2D); fitness R / R_max, fraction optimal (TimeSeries)" in shown, shown
    replay = subprocess.run([sys.executable, "-m", "evomas.experiments.cli", "replay", str(rrd)], cwd=tmp_path,
                            timeout=60, capture_output=True, text=True, env={k: v for k, v in os.environ.items()
                                                                 if k not in ("DISPLAY", "WAYLAND_DISPLAY")})
    assert replay.returncode == 1 and len(replay.stderr.strip().splitlines()) == 1, replay.stderr
    assert "no display" in replay.stderr and "--serve-web" in replay.stderr and "evomas shot" in replay.stderr
    assert_served_to_a_browser(rrd, tmp_path)


def assert_served_to_a_browser(rrd, tmp_path) -> None:
    """``evomas replay --serve-web`` answers HTTP on its port until it is stopped; a Ctrl-C to the
    command alone stops its viewer, which is gone when the command returns."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "evomas.experiments.cli", "replay", "--serve-web", "--web-port",
                             str(port), str(rrd)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, start_new_session=True)
    try:
        assert f"http://127.0.0.1:{port}" in proc.stdout.readline()
        end, status = time.monotonic() + 30, None
        while status is None and time.monotonic() < end and proc.poll() is None:
            try:
                status = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2).status
            except OSError:
                time.sleep(0.2)
        assert status == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 130
        assert not group_alive(proc.pid), "the viewer outlived the command"
    finally:
        if group_alive(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def test_sweep_writes_figure4_csv_and_png(tmp_path):
    done = evomas("sweep", "--robots", "1-3", "--runs", "2", "--budget", "400", "--no-progress",
                  "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    rows = (tmp_path / "out" / "figure4_runs.csv").read_text().splitlines()
    assert rows[0].startswith("robots,seed,cycles,converged") and len(rows) == 1 + 3 * 2
    assert (tmp_path / "out" / "figure4.png").stat().st_size > 1000
    assert "the shape of figure 4" in done.stdout or "need at least 3 sizes" in done.stdout


def test_a_terminated_sweep_leaves_no_worker_behind(tmp_path):
    """SIGTERM acts like Ctrl-C: the sweep stops its worker processes and writes nothing."""
    proc = subprocess.Popen([sys.executable, "-m", "evomas.experiments.cli", "sweep", "--robots", "8-9", "--runs", "4",
                             "--budget", "200000", "--no-progress", "--out", str(tmp_path / "out")],
                            cwd=tmp_path, start_new_session=True, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(6)  # the workers are up and simulating
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 130, proc.stderr.read()
        end = time.monotonic() + 10
        while time.monotonic() < end:
            try:
                os.killpg(proc.pid, 0)  # anything left in the sweep's process group?
            except ProcessLookupError:
                break
            time.sleep(0.2)
        else:
            pytest.fail("sweep workers still running 10 s after the sweep ended")
        assert not (tmp_path / "out").exists()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


def test_an_actor_that_crashes_is_reported_with_its_last_log_line(tmp_path):
    from evomas.bus.launcher import ActorSpec
    from evomas.experiments.runner import RunOptions, run_experiment
    from evomas.world.clock import ClockSettings
    from evomas.world.demo_world import DemoWorldSettings

    script = tmp_path / "crashing_echo.py"
    script.write_text(
        "import sys\n"
        "from evomas.agents.echo import EchoActor\n"
        "from evomas.bus.actor import run_actor\n"
        "from evomas.bus.session import parse_context\n"
        "class Crashing(EchoActor):\n"
        "    def on_message(self, key, msg):\n"
        "        if msg.tick == 50:\n"
        "            raise RuntimeError('deliberate crash at tick 50')\n"
        "        super().on_message(key, msg)\n"
        "run_actor(Crashing, parse_context())\n")
    names = ["demo/0", "demo/1"]
    world = ActorSpec("world", "evomas.world.demo_world", DemoWorldSettings(ClockSettings(tuple(names), max_ticks=300)))
    actors = [ActorSpec("demo/0", "evomas.agents.echo"), ActorSpec("demo/1", str(script))]
    result = run_experiment("demo", {n: [] for n in names}, world, actors, RunOptions(recordings=tmp_path / "rec",
                                                                                      record=False, progress=False))
    assert result.summary["ticks"] == 300 and list(result.exits) == ["demo/1"]
    assert "exit code" in result.exits["demo/1"] and "deliberate crash" in result.exit_lines()[0]


def parsers(parser, path="evomas"):
    """(command path, parser) of every command and sub-command."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, __import__("argparse")._SubParsersAction):
            for name, sub in action.choices.items():
                yield from parsers(sub, f"{path} {name}")


def test_every_option_has_help_text():
    from evomas.experiments.cli import build_parser

    bare = [f"{path} {'/'.join(a.option_strings) or a.dest}" for path, p in parsers(build_parser())
            for a in p._actions if not a.help and a.dest != "help" and not a.__class__.__name__.startswith("_Sub")]
    assert bare == []


def _script(source: str, cwd) -> subprocess.CompletedProcess:
    """``python -c source`` in ``cwd``: a CLI run with one of its parts replaced to make a fault."""
    return subprocess.run([sys.executable, "-c", source], cwd=cwd, capture_output=True, text=True, timeout=100)


LOST_WHILE_LOADING = """
import os, signal, sys
from evomas.experiments import cli, cores
loaded = cores.prepare
class Finalised:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(100_000))
def prepare(progress=True):  # a SIGTERM dropped in a finaliser while the cores load
    loaded(progress)
    Finalised()
cores.prepare = prepare
sys.exit(cli.main(["swarm", "--robots", "2", "--ticks", "200", "--no-record", "--no-progress"]))
"""


def test_a_sigterm_lost_while_the_cores_load_still_stops_the_run_before_it_starts(tmp_path):
    done = _script(LOST_WHILE_LOADING, tmp_path)
    assert "Exception ignored" in done.stderr  # CPython dropped the handler's exception
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("evomas: interrupted")
    assert not list((tmp_path / "recordings").glob("*/logs")), "a process of the run was started"


def _catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (its SigCgt mask in /proc)."""
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupt_while_the_command_imports_ends_it_with_its_line_and_130(tmp_path, sig):
    evomas = os.path.join(os.path.dirname(sys.executable), "evomas")
    proc = subprocess.Popen([evomas, "swarm", "--robots", "2", "--ticks", "300", "--no-record", "--no-progress"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while not _catches(proc.pid, signal.SIGTERM):  # the first moment it holds both (Python holds SIGINT earlier)
            assert time.monotonic() < deadline and proc.poll() is None, "the command never held the signal"
            time.sleep(0.001)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert err.strip().splitlines() == ["evomas: interrupted; every process of the run was stopped"]
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


INTERRUPTED_TWICE = """
import os, signal, sys
from evomas.bus.launcher import Launcher
from evomas.experiments import cli, runner
def interrupted(*args, **kwargs):  # the first interrupt, once every process runs
    raise KeyboardInterrupt
stop_all = Launcher._stop_all
def second(self, procs):  # the second, while the launcher stops them
    os.kill(os.getpid(), signal.SIGTERM)
    sum(range(100_000))
    stop_all(self, procs)
runner._supervise, Launcher._stop_all = interrupted, second
sys.exit(cli.main(["swarm", "--robots", "2", "--ticks", "300", "--no-record", "--no-progress"]))
"""


def test_a_second_interrupt_during_the_cleanup_leaves_no_process_of_the_run(tmp_path):
    done = _script(INTERRUPTED_TWICE, tmp_path)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("evomas: interrupted")
    assert not list((tmp_path / "recordings").glob("*/")), "the run's folder is left"


ROUTER_GOES_AT_START = """
import signal, sys
from evomas.bus.launcher import Launcher
from evomas.experiments import cli
spawn = Launcher.spawn
def spawn_then_lose_the_router(self, spec):  # the router goes once the world is started
    proc = spawn(self, spec)
    if spec.name == "world":
        self.kill_router(0, signal.SIGKILL)
    return proc
Launcher.spawn = spawn_then_lose_the_router
sys.exit(cli.main(["swarm", "--robots", "2", "--ticks", "300", "--no-record", "--no-progress"]))
"""


def test_a_router_lost_while_the_run_starts_fails_it_at_once_in_one_line(tmp_path):
    started = time.monotonic()
    done = _script(ROUTER_GOES_AT_START, tmp_path)
    assert done.returncode == 1, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith("evomas: run swarm-") and "the router ended (signal 9) while the run started" in line
    assert time.monotonic() - started < 20  # not the start's whole timeout


def test_a_sigterm_as_the_command_ends_is_never_a_death_by_the_signal(tmp_path):
    """Once the summary is out the command ends at once; before, the interpreter's shutdown
    took a few hundred ms, and a SIGTERM there ended it by the signal's default action."""
    evomas = os.path.join(os.path.dirname(sys.executable), "evomas")
    proc = subprocess.Popen([evomas, "swarm", "--robots", "2", "--ticks", "300", "--no-record", "--no-progress"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout.readline().startswith("run swarm-")  # the summary's first line
        time.sleep(0.15)
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)
        assert proc.returncode in (0, 130)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


BROKEN_BY_A_LOST_ONE = """
import os, signal, sys
from evomas.experiments import cli, cores
class Finalised:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(100_000))
def prepare(progress=True):  # as numba's compiler, left broken by the interrupt it dropped
    Finalised()
    raise RuntimeError("no compiled object yet for <Library 'sense_core'>")
cores.prepare = prepare
sys.exit(cli.main(["swarm", "--robots", "2", "--ticks", "200", "--no-record", "--no-progress"]))
"""


def test_an_error_that_follows_a_lost_interrupt_is_reported_as_the_interrupt(tmp_path):
    done = _script(BROKEN_BY_A_LOST_ONE, tmp_path)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "evomas: interrupted; every process of the run was stopped"


WHILE_THE_PARSER_LOADS = """
import os, signal, sys
from evomas.experiments import cli, plugins
found = plugins.registered
def registered():  # a SIGTERM while the parser loads the experiments
    os.kill(os.getpid(), signal.SIGTERM)
    sum(range(100_000))
    return found()
plugins.registered = registered
sys.exit(cli.main(["swarm", "--robots", "2", "--ticks", "200", "--no-record", "--no-progress"]))
"""


def test_an_interrupt_while_the_parser_loads_the_experiments_is_130_and_one_line(tmp_path):
    done = _script(WHILE_THE_PARSER_LOADS, tmp_path)
    assert (done.returncode, done.stderr.strip()) == (130, "evomas: interrupted; every process of the run was stopped")


def _swarm_with(patch: str, *options: str) -> str:
    """The source of a short swarm run through the CLI after ``patch`` (code that replaces a
    part of the launcher to make a fault; ``os``, ``signal``, ``launcher`` and ``Launcher`` are
    imported for it)."""
    argv = ["swarm", "--robots", "2", "--ticks", "300", "--no-progress", *options]
    return (f"import os, signal, sys\nfrom evomas.bus import launcher\nfrom evomas.bus.launcher import Launcher\n"
            f"from evomas.experiments import cli\n{patch}\nsys.exit(cli.main({argv!r}))\n")


ROUTER_GOES_BEFORE_THE_LAUNCHER_CONNECTS = _swarm_with("""
ready = Launcher._wait_router_ready
def ready_then_gone(self, router):
    ready(self, router)
    router.send_signal(signal.SIGKILL)
    router.wait()
Launcher._wait_router_ready = ready_then_gone""", "--no-record")


ROUTER_GOES_BEFORE_IT_IS_READY = _swarm_with("""
read = launcher._readline
def term_first(proc, timeout):
    proc.send_signal(signal.SIGTERM)  # as the router starts, before its "ready"
    proc.wait()
    return read(proc, timeout)
launcher._readline = term_first""", "--no-record")


@pytest.mark.parametrize(("script", "says"), [
    (ROUTER_GOES_BEFORE_THE_LAUNCHER_CONNECTS, "evomas: the launcher could not reach the run's router: "),
    (ROUTER_GOES_BEFORE_IT_IS_READY, "evomas: the run's router ended (signal 15) while it started"),
], ids=["before the launcher connects", "before it is ready"])
def test_a_router_lost_as_the_run_starts_is_one_line(tmp_path, script, says):
    done = _script(script, tmp_path)
    assert done.returncode == 1, done.stderr
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(says), line


INTERRUPTED_WHILE_IT_MERGES = _swarm_with("""
close = Launcher._close
def interrupted_first(self, merge):
    os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C as the run's end begins: noted, the cleanup goes on
    return close(self, merge)
Launcher._close = interrupted_first""", "--no-until-converged")


def test_an_interrupt_while_the_run_ends_is_reported_once_the_recording_is_whole(tmp_path):
    done = _script(INTERRUPTED_WHILE_IT_MERGES, tmp_path)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines() == ["evomas: interrupted; every process of the run was stopped"]
    (rrd,) = (tmp_path / "recordings").glob("*.rrd")  # merged, whole
    assert sorted(p.suffix for p in (tmp_path / "recordings").iterdir()) == [".rrd", ".toml"]


def test_a_hand_started_actor_runs_the_module_it_is_given(monkeypatch):
    """``evomas actor robot --module evomas.agents.swarm.rule_actor``: a robot of a rule's run,
    started by hand."""
    from evomas.bus.warm import warm_spawn
    from evomas.experiments import cli

    started = []

    class Started:
        def __init__(self, argv, **_):
            started.append(argv)

        def wait(self):
            return 0

    monkeypatch.setattr(warm_spawn.subprocess, "Popen", Started)
    common = ["--run", "medea-1", "--connect", "tcp/h:1", "--credentials", "c", "--spawn", "fresh"]
    assert cli.main(["actor", "robot", "--id", "3", *common, "--module", "evomas.agents.swarm.rule_actor"]) == 0
    assert cli.main(["actor", "robot", "--id", "3", *common]) == 0
    assert [argv[1:6] for argv in started] == [["-m", "evomas.agents.swarm.rule_actor", "--run", "medea-1", "--name"],
                                               ["-m", "evomas.agents.swarm.robot_actor", "--run", "medea-1", "--name"]]
