"""`waterentry campaign` on a real LocalCluster of two worker processes.

The runs are camera-less (published entry states of the shipped vehicle,
varied, with Table 1 as reference) so that each validates in a few seconds;
one run folder is broken. Oracle: each run validated alone by `waterentry
validate` gives the same comparison as inside the campaign.
"""

from __future__ import annotations

import json
import math
import socket
import time

import pytest

from conftest import PAPER_SMALL_MC
from pipeline.cli import main
from test_validate import make_run

ENTRIES = [(21.7, 19.48, 25.43, 59.93), (20.0, 17.0, 10.0, 55.0), (23.0, 20.0, 35.0, 62.0)]


def _runs(tmp_path):
    runs = []
    for k, (vx, vy, om, th) in enumerate(ENTRIES):
        run = make_run(tmp_path / "runs", name=f"entry-{k}")
        text = (run / "run.toml").read_text()
        text = text.replace("vx_ms = 21.7", f"vx_ms = {vx}").replace("vy_ms = 19.48", f"vy_ms = {vy}")
        text = text.replace("omega_degs = 25.43", f"omega_degs = {om}")
        text = text.replace("theta_deg = 59.93", f"theta_deg = {th}")
        a = th - math.degrees(math.atan2(vy, vx))
        text = text.replace("alpha_deg = 18.02", f"alpha_deg = {a:.4f}")
        text = text.replace('name = "mini"', f'name = "entry-{k}"')
        (run / "run.toml").write_text(text)
        runs.append(run)
    broken = tmp_path / "runs" / "broken"
    broken.mkdir()
    (broken / "run.toml").write_text("[run]\nname = \"broken\"\n[vehicle]\nlength_m = -1\n")
    return runs, broken


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    runs, broken = _runs(tmp)
    out = tmp / "out"
    argv = ["campaign", *map(str, runs), str(broken), "--out", str(out), "--root", str(tmp),
            "--workers", "2", "--mc", "8", "--quiet"]
    rc = main(argv)
    return tmp, runs, broken, out, rc, argv


def test_every_run_is_a_task_and_a_failure_stops_none(campaign, capsys):
    tmp, runs, broken, out, rc, _ = campaign
    assert rc == 4                       # some runs failed
    doc = json.loads((out / "campaign.json").read_text())
    assert doc["n_runs"] == 4 and doc["n_failed"] == 1
    assert "LocalCluster, 2 worker processes" in doc["cluster"]
    by = {o["run"]: o for o in doc["runs"]}
    assert by["broken"]["error"] and "\n" not in by["broken"]["error"]
    assert "length_m" in by["broken"]["error"]
    for run in runs:
        o = by[run.name]
        assert o["error"] is None and o["n_checks"] > 0
        assert (tmp / "reports" / run.name / "report.html").is_file()
    html = (out / "campaign.html").read_text()
    for run in runs:
        assert f'href="../reports/{run.name}/report.html"' in html
    assert "broken" in html and "Model error against the entry state" in html
    assert (out / "campaign.pdf").read_bytes().startswith(b"%PDF")


def test_a_run_gives_what_it_gives_alone(campaign, tmp_path):
    tmp, runs, _, out, _, _ = campaign
    by = {o["run"]: o for o in json.loads((out / "campaign.json").read_text())["runs"]}
    assert main(["validate", str(runs[1]), "--root", str(tmp_path), "--mc", "8", "--quiet"]) == 0
    alone = json.loads((tmp_path / "data/processed" / runs[1].name / "comparison.json").read_text())
    ref = alone["trajectory"]["reference"]
    assert by[runs[1].name]["metrics"]["reference.slope_rms_deg"] == ref["slope_rms_deg"]
    assert by[runs[1].name]["passed"] == alone["verdict"]["passed"]


def test_rerun_with_nothing_changed_does_no_work(campaign):
    tmp, runs, _, out, _, argv = campaign
    assert main(argv) == 4
    doc = json.loads((out / "campaign.json").read_text())
    for o in doc["runs"]:
        if o["error"] is None:
            assert o["ran"] == [] and len(o["cached"]) > 0


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    with socket.socket() as s:          # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    runs, _ = _runs(tmp_path)
    t0 = time.monotonic()
    rc = main(["campaign", str(runs[0]), "--out", str(tmp_path / "o"), "--scheduler",
               f"tcp://127.0.0.1:{port}", "--quiet"])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 2 and took < 20
    assert len(err.strip().splitlines()) == 1 and f"127.0.0.1:{port}" in err
    assert not (tmp_path / "o").exists()


def test_bad_options(tmp_path, capsys):
    runs, _ = _runs(tmp_path)
    assert main(["campaign", str(runs[0]), str(runs[0]), "--out", str(tmp_path / "o")]) == 2
    assert "two runs named" in capsys.readouterr().err
    assert main(["campaign", str(runs[0]), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2


def test_monte_carlo_and_sweep_as_tasks_give_the_same_bytes(tmp_path):
    # the validate Monte Carlo and a sweep split into Dask tasks on 2 worker processes
    run = _runs(tmp_path)[0][0]
    for root, extra in ((tmp_path / "one", []), (tmp_path / "two", ["--workers", "2"])):
        assert main(["validate", str(run), "--root", str(root), "--mc", "24", "--quiet",
                     *extra]) == 0
    for name in ("mc_band.csv", "mc_paths.csv", "mc_summary.json", "comparison.json"):
        a = (tmp_path / "one/data/processed" / run.name / name).read_bytes()
        b = (tmp_path / "two/data/processed" / run.name / name).read_bytes()
        assert a == b, name
    for out, extra in ((tmp_path / "s1", []), (tmp_path / "s2", ["--workers", "2"])):
        assert main(["sweep", "--speed", "20", "--slope", "60", "--alpha", "0,10,-10",
                     "--dt", "1e-3", "--t-end", "0.1", "--out", str(out), "--quiet",
                     *extra]) == 0
    assert (tmp_path / "s1/summary.csv").read_bytes() == (tmp_path / "s2/summary.csv").read_bytes()
    for p in sorted((tmp_path / "s1/cases").iterdir()):
        assert p.read_bytes() == (tmp_path / "s2/cases" / p.name).read_bytes()


def test_tracking_tasks_give_what_one_validate_gives(paper_small, paper_small_validated,
                                                     tmp_path):
    # a run with both cameras: its two tracking stages run as tasks of their own
    # on 2 workers, the rest on their outcomes; oracle: `waterentry validate`
    # alone (the session's validation of the run), every processed file and the
    # report byte for byte
    run = paper_small
    rc, alone = paper_small_validated
    assert rc == 0
    tasks = tmp_path / "tasks"
    argv = ["campaign", str(run), "--out", str(tmp_path / "out"), "--root", str(tasks),
            "--workers", "2", "--mc", str(PAPER_SMALL_MC), "--quiet"]
    assert main(argv) == 0
    (o,) = json.loads((tmp_path / "out" / "campaign.json").read_text())["runs"]
    assert o["error"] is None
    assert o["ran"][:2] == ["track_onshore", "track_underwater"] and "report" in o["ran"]
    for sub in ("data/processed/paper-small", "reports/paper-small"):
        a, b = sorted((alone / sub).iterdir()), sorted((tasks / sub).iterdir())
        assert [p.name for p in a] == [p.name for p in b]
        for pa, pb in zip(a, b):
            assert pa.read_bytes() == pb.read_bytes(), pa.name
    # the manifest kept the tracking stages: a rerun does no work
    assert main(argv) == 0
    (o,) = json.loads((tmp_path / "out" / "campaign.json").read_text())["runs"]
    assert o["ran"] == [] and o["cached"][:2] == ["track_onshore", "track_underwater"]


def test_a_failing_tracking_task_is_the_runs_error(tmp_path):
    from pipeline.campaign.runs import track_task, validate_task

    runs, _ = _runs(tmp_path)
    bad = {"error": "stage track_onshore: onshore.mp4: no frame decodes", "seconds": 0.5}
    o = validate_task(str(runs[0]), str(tmp_path), 8, 1, tracked=[bad])
    assert o["error"] == bad["error"] and o["ran"] == [] and o["seconds"] >= 0.5
    # a camera-less run: its tracking task runs nothing and fails nothing
    t = track_task(str(runs[0]), str(tmp_path), "onshore")
    assert t["error"] is None and t["ran"] == [] and t["entries"] == {}
