"""A batch of the user's own SUMO scenario (issue 27): each run's SUMO outputs (tripinfo, summary, fcd)
in its own folder, with 2 workers; the spec's file names relative to the spec."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from netgen import straight_net


@pytest.mark.slow
def test_a_two_worker_batch_keeps_every_runs_tripinfo_summary_and_fcd(tmp_path, capsys):
    import sys

    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "sumo"))
    from test_outputs import write_scenario

    from sumo_bridge.studies.batch import run_batch
    from sumo_bridge.studies.spec import load_study

    net = straight_net(tmp_path / "net", length_m=1500.0, n_edges=5)
    study_dir = tmp_path / "study"
    write_scenario(study_dir / "scen", net, '<tripinfo-output value="trips.xml"/>\n    <summary-output '
                   'value="out/summary.xml"/>\n    <fcd-output value="fcd.xml"/>\n')
    (study_dir / "spec.toml").write_text(
        '[scenario]\nsumocfg = "scen/s.sumocfg"\nroute = "e1,e2"\nego_depart_s = 20.0\nduration_s = 3.0\n\n'
        '[sweep]\ncontroller = ["st-smc", "stanley"]\nseed = [0, 1]\n')
    study = load_study(study_dir / "spec.toml")  # from another folder: the .sumocfg is found next to the spec
    assert study.runs[0].scenario.sumocfg == str((study_dir / "scen" / "s.sumocfg").resolve())
    out = tmp_path / "batch"
    res = run_batch(study, out, workers=2)
    assert res.n_failed == 0 and res.n_runs == 4
    err = capsys.readouterr().err  # the moved outputs: one note each for the whole batch
    assert err.count("note: tripinfo-output: written to ") == 1 and f"{out}/runs/<run_id>/trips.xml" in err
    contents = set()
    for r in study.runs:
        folder = out / "runs" / r.run_id
        for f in ("trips.xml", "out/summary.xml", "fcd.xml"):
            assert (folder / f).is_file(), (r.name, f)
        ego = ET.parse(folder / "trips.xml").getroot().find("tripinfo[@id='ego']")
        assert ego is not None
        contents.add((folder / "fcd.xml").read_bytes())
        steps = ET.parse(folder / "out" / "summary.xml").getroot().findall("step")
        # once a second from the handover at the ego's depart (20 s; the warm-up's outputs are not kept) to 23 s
        assert 4 <= len(steps) <= 5 and float(steps[0].get("time")) == pytest.approx(20.0)
        ids = {v.get("id") for v in ET.parse(folder / "fcd.xml").getroot().iter("vehicle")}
        assert "ego" in ids
        rec = (out / "runs" / f"{r.run_id}.json").read_text()
        assert "sumo_notes" in rec
    assert len(contents) == 4  # four runs (two laws, two traffic seeds), four different files
    assert not (study_dir / "scen" / "trips.xml").exists()
