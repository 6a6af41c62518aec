import pytest
"""`lateral-study bench --quick` runs and prints every figure and the goals (timings are reported, not
asserted: the machine is shared; the figures' consistency is)."""

import json
import subprocess
import sys

pytestmark = pytest.mark.slow  # the whole module: its tests run real studies (pytest -m "not slow" skips it)


def test_bench_quick_prints_every_figure_and_the_goals(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "bench", "--quick", "--json", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for k in (*range(1, 11), 14, 15):
        assert f"({k})" in r.stdout, r.stdout
    assert "goals:" in r.stdout and "load average" in r.stdout
    res = json.loads(out.read_text())
    for key in ("1_floor_s", "2_cosim_libsumo_s", "2_over_1", "3_cosim_traci_s", "3_over_2", "3_traci_us_per_step",
                "4_paper_s", "4_paper_steps_per_s", "5_kernel_steps_per_s", "5_plain_python_steps_per_s",
                "5_speedup", "6_startup_run_s", "6_startup_bare_s", "6_startup_ratio", "8_no_traffic_us_per_step",
                "8_offline_us_per_step"):
        assert res[key] > 0, key
    assert res["2_over_1"] == res["2_cosim_libsumo_s"] / res["1_floor_s"]
    assert res["6_startup_ratio"] == res["6_startup_run_s"] / res["6_startup_bare_s"]
    assert 0 < res["1_mean_vehicles"] <= 51  # the ego and at most the 50 background vehicles
    b = res["7_batch"]
    assert b["runs"] == 6 and b["workers"] == 2 and b["sum_wall_loop_s"] > 0
    assert b["bound_s"] == 1.3 * b["sum_wall_loop_s"] / 2 + 2.0 and b["wall_s"] > 0
    assert "9_cold" not in res  # skipped with --quick
    assert [row["traffic"] for row in res["10_levels"]] == [0, 50]
    assert all(row["floor_us_per_step"] > 0 and row["cosim_us_per_step"] > 0 for row in res["10_levels"])
    goals = {g["goal"]: g for g in res["goals"]}
    assert set(goals) == {"coupling_ratio", "kernel_speedup", "startup_ratio", "no_traffic_step_us", "pacejka_speed"}
    assert res["14_pacejka_over_dugoff"] == res["14_pacejka_steps_per_s"] / res["14_dugoff_steps_per_s"]
    assert res["15_mpc_solves"] == 100 and res["15_mpc_failures"] == 0  # 5 s at one solve per 50 ms
    assert 0 < res["15_mpc_solve_median_s"] <= res["15_mpc_solve_p99_s"]
    for g in goals.values():  # the verdict is the comparison it prints
        assert g["met"] == (g["value"] <= g["bound"] if g["op"] == "<=" else g["value"] >= g["bound"])
        assert ("met    " if g["met"] else "NOT MET") in r.stdout
    assert "Retrying" not in r.stdout  # TraCI's connection chatter is kept out of the report
