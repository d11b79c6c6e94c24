"""Gain files (erectctl.controllers.gainfile): TOML in and out, validated, and the one
place that turns what a user passes as ``gains=`` into what a controller needs."""

import pytest

import erectctl
from erectctl import Gains, ParameterError, PIDGains
from erectctl.controllers.adaptive_allocation import AllocationAdaptation
from erectctl.controllers.gainfile import GainSet, coerce_gains


def test_template_round_trips_and_documents_every_field(tmp_path):
    path = tmp_path / "gains.toml"
    g = GainSet(rise=Gains(k1=12.5), pid=PIDGains(kC=2.0),
                allocation=AllocationAdaptation(gamma=4.0))
    text = g.to_toml(path)
    assert GainSet.from_toml(path) == g
    assert path.read_text(encoding="utf-8") == text
    for line in text.splitlines():
        if "=" in line and not line.startswith("#"):
            assert "# [" in line, line                     # unit and meaning
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())   # atomic write


def test_missing_tables_and_fields_take_the_defaults():
    g = GainSet.from_toml("[pid]\nkP = 50.0\n")
    assert g.pid.kP == 50.0 and g.pid.kI == PIDGains().kI
    assert g.rise == Gains() and g.allocation == AllocationAdaptation()


@pytest.mark.parametrize("text, match", [
    ("[rise]\nk9 = 1.0\n", "unknown gain.*rise.k9"),
    ("[rise]\nk1 = -1.0\n", "gains.k1 = -1 1/s is outside"),
    ('[pid]\nkP = "fast"\n', "pid.kP"),
    ("[lqr]\nq = 1.0\n", "unknown table"),
    ("rise = 3\n", "must be a table"),
    ("[rise\nk1 = 1\n", "malformed TOML"),
    ("[allocation]\na_min = 0.9\n", "a_min"),
])
def test_bad_gain_texts_name_the_field(text, match):
    with pytest.raises(ParameterError, match=match):
        GainSet.from_toml(text)


def test_binary_gain_file_is_refused(tmp_path):
    path = tmp_path / "g.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(ParameterError, match="not UTF-8"):
        GainSet.from_toml(path)


def test_coerce_gains_takes_every_form_and_refuses_the_wrong_kind():
    assert coerce_gains("RISE-TAS", None) == Gains()
    assert coerce_gains("PID-CC", {"kP": 41.0}).kP == 41.0
    assert coerce_gains("RFC-TAS", GainSet(rise=Gains(k2=7.0))).k2 == 7.0
    with pytest.raises(ParameterError, match="needs erectctl.PIDGains, got erectctl.Gains"):
        coerce_gains("PID-CC", Gains())
    with pytest.raises(ParameterError, match=r"unknown gain\(s\) gains.kP"):
        coerce_gains("RISE-TAS", {"kP": 1.0})      # the dict of the wrong kind
    with pytest.raises(ParameterError, match="must be an erectctl.Gains"):
        coerce_gains("RISE-NN-TAS", [10.0, 10.0])


def test_a_gain_set_reaches_the_run():
    res = erectctl.simulate("PID-CC", 1, gains=GainSet(pid=PIDGains(kP=60.0)), t_final=2.0)
    ref = erectctl.simulate("PID-CC", 1, gains=PIDGains(kP=60.0), t_final=2.0)
    assert res.tracking == ref.tracking
    ctrl = erectctl.paper_controller("RISE-TAS", gains=GainSet(
        allocation=AllocationAdaptation(gamma=3.0)), allocation="adaptive")
    assert ctrl.parameter("gamma_a") == 3.0


# -- the command line --------------------------------------------------------------------

def test_cli_writes_the_template_and_refuses_to_overwrite_it(tmp_path, capsys):
    from helpers import run_cli
    path = tmp_path / "g.toml"
    status, out, _err = run_cli(["gains", "--write", str(path)], capsys)
    assert status == 0 and path.exists()
    assert GainSet.from_toml(path) == GainSet()
    status, _out, err = run_cli(["gains", "--write", str(path)], capsys)
    assert status == 2 and "exists" in err and len(err.strip().splitlines()) == 1
    status, out, _err = run_cli(["gains", "--check", str(path)], capsys)
    assert status == 0 and "k1 = 10.0" in out


def test_cli_gain_file_reaches_check_gains_and_linearize(tmp_path, capsys):
    from helpers import run_cli
    path = tmp_path / "g.toml"
    GainSet(rise=Gains(k1=0.1, k2=0.1)).to_toml(path)
    status, _out, _err = run_cli(["check-gains", "--gains", str(path)], capsys)
    assert status == 1                                   # Lambda not positive definite
    status, _out, _err = run_cli(["check-gains", "--gains", str(path), "--k1", "10",
                                  "--k2", "10"], capsys)
    assert status == 0                                   # flags override the file
    status, out, _err = run_cli(["linearize", "--angle", "30", "--controller", "PID-CC",
                                 "--gains", str(path), "--json"], capsys)
    assert status == 0 and '"controller": "PID-CC"' in out


def test_cli_gain_file_reaches_simulate(tmp_path, capsys):
    import json

    from helpers import run_cli
    path = tmp_path / "g.toml"
    gains = GainSet(pid=PIDGains(kP=20.0))
    gains.to_toml(path)
    status, out, _err = run_cli(["simulate", "--controller", "PID-CC", "--t-final", "2",
                                 "--gains", str(path), "--json"], capsys)
    assert status == 0
    data = json.loads(out)
    assert data["gains"]["pid"]["kP"] == 20.0
    got = data["results"][0]["tracking"]["Me"]
    ours = erectctl.simulate("PID-CC", 1, gains=gains, t_final=2.0).tracking.Me
    paper = erectctl.simulate("PID-CC", 1, t_final=2.0).tracking.Me
    assert got == pytest.approx(ours, rel=1e-9)
    assert abs(ours - paper) > 1e-3 * paper              # the file changed the run


@pytest.mark.parametrize("text", ["[rise]\nk9 = 1\n", "[pid]\nkP = -4\n", "\x00\x01"])
def test_cli_refuses_bad_gain_files_with_one_line(tmp_path, capsys, text):
    from helpers import run_cli
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    for argv in (["gains", "--check", str(path)],
                 ["check-gains", "--gains", str(path)],
                 ["linearize", "--angle", "30", "--controller", "RISE-TAS", "--gains", str(path)],
                 ["simulate", "--controller", "PID-CC", "--gains", str(path), "--json"]):
        status, _out, err = run_cli(argv, capsys)
        assert status == 2, argv
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_collision_switch_and_derived_lambda_round_trip():
    """The typed collision switch is written as its string; a derived (None) stage_lambda
    is left out of the file (TOML has no null) and comes back as None."""
    from erectctl.controllers.gainfile import GainSet
    g = GainSet()
    text = g.to_toml()
    assert 'collision = "paper"' in text and "# stage_lambda = (derived)" in text
    assert GainSet.from_toml(text) == g
    h = GainSet.from_toml('[rise]\ncollision = "events"\nstage_lambda = 0.1\n')
    assert h.rise.collision == "events" and h.rise.stage_lambda == 0.1
    assert GainSet.from_toml(h.to_toml()) == h
    with pytest.raises(erectctl.ParameterError, match="gains.collision"):
        GainSet.from_toml('[rise]\ncollision = "sometimes"\n')
