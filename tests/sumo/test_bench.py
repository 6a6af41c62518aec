"""`lateral-study bench --quick` runs and prints all six figures (timings are reported, not asserted)."""

import json
import subprocess
import sys


def test_bench_quick_prints_all_six_figures(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "bench", "--quick", "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for k in range(1, 7):
        assert f"({k})" in r.stdout, r.stdout
    res = json.loads(out.read_text())
    for key in ("1_floor_s", "2_cosim_libsumo_s", "2_over_1", "3_cosim_traci_s", "3_over_2", "4_paper_s",
                "4_paper_steps_per_s", "4_paper_realtime_factor", "5_kernel_steps_per_s",
                "5_plain_python_steps_per_s", "5_speedup", "3_no_traffic_traci_plain_calls_s", "3_no_traffic_ratio"):
        assert res[key] > 0, key
    assert 0 < res["1_mean_vehicles"] <= 51  # the ego and at most the 50 background vehicles
    assert res["3_per_step_us"]["loop_without_sumo"] > 0 and res["3_per_step_us"]["sumo"] > 0
    assert [row["traffic"] for row in res["6_levels"]] == [0, 50]
    assert all(row["floor_us_per_step"] > 0 and row["cosim_us_per_step"] > 0 for row in res["6_levels"])
    assert "Retrying" not in r.stdout  # TraCI's connection chatter is kept out of the report
