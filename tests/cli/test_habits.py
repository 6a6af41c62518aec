"""The smaller points of issue 27 that are behaviour: a typo gets "did you mean", `controllers` cites a
docs/model.md the installed package has, a study spec's file names are relative to the spec."""

from __future__ import annotations

import pytest

from sumo_bridge.cli import main


@pytest.mark.parametrize("argv, hint", [
    (["rnu"], "(did you mean 'run'?)"),
    (["run", "--trafic", "5"], "(did you mean '--traffic' for '--trafic'?)"),
    (["run", "--controller", "st-smcc", "--backend", "none"], "(did you mean 'st-smc'?)"),
    (["run", "--network", "paper_trak", "--backend", "none"], "(did you mean 'paper_track'?)"),
    (["run", "--config", "realstic"], "(did you mean 'realistic'?)"),
    (["run", "--gain", "c_1pss=3", "--backend", "none", "--duration", "0.1"], "(did you mean 'c_1ps' for 'c_1pss'?)"),
    (["run", "--noise", "e_yy=0.1"], "(did you mean 'e_y'?)"),
    (["controllers", "stanly"], "(did you mean 'stanley'?)"),
])
def test_a_typo_gets_did_you_mean(argv, hint, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and hint in err[0], err


def test_a_scenario_file_key_typo_gets_did_you_mean(tmp_path):
    from sumo_bridge.errors import UserError
    from sumo_bridge.sim.scenario import scenario_from_mapping

    with pytest.raises(UserError, match=r"\(did you mean 'duration_s' for 'duraton_s'\?\)"):
        scenario_from_mapping({"duraton_s": 5.0})
    from sumo_bridge.errors import did_you_mean

    assert did_you_mean("zzzz", ["run", "batch"]) == ""  # nothing close: no guess


def test_controllers_names_where_docs_model_md_is(capsys):
    from pathlib import Path

    assert main(["controllers", "smc-sat"]) == 0
    out = capsys.readouterr().out
    assert "docs/model.md 3.1" in out  # the meaning column cites it ...
    line = [ln for ln in out.splitlines() if ln.startswith("docs/model.md (the sections cited above): ")]
    assert line and Path(line[0].split(": ", 1)[1]).is_file()  # ... and says where it is


def test_a_spec_names_files_relative_to_itself(tmp_path, monkeypatch):
    from sumo_bridge.studies.spec import anchor_paths

    (tmp_path / "spec" / "demand").mkdir(parents=True)
    for f in ("s.sumocfg", "demand/a.rou.xml", "demand/b.rou.xml"):
        (tmp_path / "spec" / f).write_text("<x/>")
    (tmp_path / "cwd_only.net.xml").write_text("<net/>")
    monkeypatch.chdir(tmp_path)
    got = anchor_paths({"sumocfg": "s.sumocfg", "routes": "demand/a.rou.xml, demand/b.rou.xml",
                        "network": "cwd_only.net.xml", "additional": "/abs/x.add.xml"}, tmp_path / "spec")
    assert got["sumocfg"] == str((tmp_path / "spec" / "s.sumocfg").resolve())
    assert got["routes"] == ",".join(str((tmp_path / "spec" / "demand" / f).resolve()) for f in ("a.rou.xml", "b.rou.xml"))
    assert got["network"] == "cwd_only.net.xml" and got["additional"] == "/abs/x.add.xml"
    assert anchor_paths({"network": "paper_track"}, tmp_path / "spec") == {"network": "paper_track"}
