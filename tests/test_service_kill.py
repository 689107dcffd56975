"""`kill -9` at random moments while `packtherm run` replays a log as a bus carries it,
restarted each time by a supervisor loop (tests/kill_harness.py; twenty kills:
bench/bench_faults.py). Each restart loads the state, resumes from the last tick before the
kill (or the one before: SOC and temperature within one tick's change), goes on counting
ticks, and the forecasts have neither duplicate timestamps nor holes beyond the downtime."""

from __future__ import annotations

import pytest
from kill_harness import analyse, problems, read_log_lines, reference_estimates, supervise
from service_helpers import BUNDLED_LOG

pytestmark = pytest.mark.slow

KILLS = 3


def test_kill_9_at_random_moments_under_a_supervisor(tmp_path):
    # 30 s at 10x: four starts of the service, each 2-5 s on a loaded 2-core machine, and
    # three lives of up to 1.5 s after the first publish, with log left for the last life
    lines = read_log_lines(BUNDLED_LOG, 300.0, 600.0)
    result = supervise(lines, tmp_path, kills=KILLS, speed=10.0, seed=28, alive_s=(0.3, 1.5))
    got = analyse(result, reference_estimates(lines, tmp_path))
    assert problems(got, KILLS) == []
    assert got["forecasts"] >= 50
