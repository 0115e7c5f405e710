"""The recorder calls a run complete only with every message the scenario fixes, not the loop's topics alone.

CI once lost the last 161 of 1,501 /clock messages of a run that said complete=True: a sample lost
on the way waits for its writer's next heartbeat to be resent, the loop (paced by its own topics)
finished first, and the file closed. DDS cannot be made to lose a chosen sample, so a real
RecorderNode is handed a real run's messages through its local readers (refeed.py) with some held
back to the end: /clock's tail, the sensor's and the detector's last message, the last alarm (their
number follows from the statuses' alarm bits). It must not close before them, and must close by
itself after them, writing what the run wrote.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import rsw

from integration.procs import free_domain
from integration.readers import raw_by_topic
from integration.test_beyond_graph import write_scenario
from rsw_graph import origin, topics
from rsw_graph.params import RunParams, params_yaml

REFEED = Path(__file__).with_name("refeed.py")
STEPS = 300


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A noisy run with the detector whose DoS rate is above its design's: sensor, detector and alarms."""
    d = tmp_path_factory.mktemp("completion")
    sc_file = write_scenario(d, "example3-noisy", {"beta_bar": 0.35}, steps=STEPS,
                             design={"rho_s": 0.1, "rho_u": 0.4, "mu": 1.1, "alpha_bar": 0.13, "beta_bar": 0.13},
                             detector={"kind": "cusum", "threshold": 3.0})
    out = d / "source.mcap"
    res = rsw("run", str(sc_file), "--out", str(out))
    assert res.returncode == 0, res.stderr
    return sc_file, out


@pytest.mark.parametrize("hold", ["clock-tail", "last-alarm", "last-sensor", "last-detector"])
def test_the_file_waits_for_every_message_the_scenario_fixes(source: tuple[Path, Path], tmp_path: Path,
                                                             hold: str) -> None:
    sc_file, src = source
    want = raw_by_topic(src)
    assert len(want[topics.CLOCK]) == STEPS + 1 and len(want[topics.SENSOR]) == STEPS
    assert len(want[topics.DETECTOR]) == STEPS and len(want[topics.ALARM]) >= 1  # what is held back exists
    out = tmp_path / "refed.mcap"
    params = tmp_path / "params.yaml"
    params.write_text(params_yaml(RunParams(scenario_file=str(sc_file), output=str(out), run_id="refeed")))
    env = {**os.environ, "ROS_DOMAIN_ID": str(free_domain())}
    env.pop(origin.ENV, None)  # no origin key: local deliveries are untagged anyway
    proc = subprocess.run([sys.executable, str(REFEED), str(src), str(params), hold], capture_output=True,
                          text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["fed_last"] >= 1
    assert got == {"closed_early": False, "completed": True, "fed_last": got["fed_last"]}, got
    refed = raw_by_topic(out)
    for topic, msgs in want.items():
        if topic != topics.ROSOUT:
            assert sorted(refed.get(topic, [])) == sorted(msgs), topic
