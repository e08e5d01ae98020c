"""The generated benchmarks page: every figure with its spread, baseline and ratio."""

import importlib.util
import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench"


def _report():
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location("report", BENCH / "report.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["report"] = module  # dataclasses look their module up
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCH))


def test_the_page_gives_each_figure_its_spread_baseline_and_ratio():
    report = _report()
    results = {"bench_bus": {"rtt_us": 400.0, "raw_rtt_us": 320.0, "spread": {"rtt_us": [380.0, 450.0]}},
               "bench_swarm": {"realtime_factor_4": 12.5, "spread": {}}}
    run = {"commit": "abc1234", "machine": [["cores", "2"]], "busy": []}
    text = report.page(results, run, 0.0)
    assert "| round trip between two actors (asyncio shell, strict codec) | 400 us | 380-450 | 320 (bare" in text
    assert "| 1.25 | `rtt_us` |" in text
    assert "| 12.5 x | 12.5-12.5 | 1 (real time) | 12.5 |" in text
    assert "## bench_humanoid" in text and "Not measured in this run." in text
    assert "| its 99th percentile | not measured |" in text
    assert "1970-01-01 00:00 UTC" in text and "| cores | 2 |" in text and "`abc1234`" in text


def test_every_figure_names_a_bench_that_the_page_runs():
    report = _report()
    assert {f.bench for f in report.FIGURES} == set(report.BENCHES)
    assert all(json.dumps(args) for args in report.BENCHES.values())


def test_a_bench_run_on_its_own_says_when_and_on_which_commit():
    report = _report()
    results = {"bench_launch": {"launch_s_4": 0.5, "launch_s_4_fresh": 3.0, "spread": {}}}
    run = {"commit": "abc1234", "machine": [], "busy": []}
    alone = {"bench_launch": {"commit": "def5678", "when": 86400.0, "busy": [],
                              "machine": [["load (1, 5, 15 min)", "0.10 0.20 0.30"]]}}
    text = report.page(results, run, 0.0, alone)
    section = text.split("## bench_launch")[1]
    assert "Measured on its own, 1970-01-02 00:00 UTC on commit `def5678` (load 0.10 0.20 0.30)." in section
    assert "| 0.167 | `launch_s_4` |" in section
    assert "Measured on its own" not in text.split("## bench_launch")[0]
