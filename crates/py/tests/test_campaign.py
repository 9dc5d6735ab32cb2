"""Campaigns from Python: the same runs.csv and stats.json bytes as `deckland campaign`, run
here and on a local Ray cluster of two workers; a campaign's runs as scenarios."""

import json
import os
import pickle
import subprocess

import pytest

import deckland
from deckland.campaign import Campaign, run

DECKLAND = os.environ.get("DECKLAND_BIN")
RUNS = 6


@pytest.fixture(scope="module")
def cli_files(tmp_path_factory):
    if not DECKLAND:
        pytest.skip("DECKLAND_BIN (the deckland binary) is not set")
    out = tmp_path_factory.mktemp("cli")
    subprocess.run([DECKLAND, "campaign", "paper-robustness", "--runs", str(RUNS), "--out",
                    str(out)], check=True, capture_output=True)
    return (out / "runs.csv").read_bytes(), (out / "stats.json").read_text()


def test_a_serial_campaign_writes_the_clis_files(cli_files, tmp_path):
    result = run("paper-robustness", runs=RUNS, out=tmp_path)
    assert (tmp_path / "runs.csv").read_bytes() == result.runs_csv == cli_files[0]
    assert (tmp_path / "stats.json").read_text() == result.stats_json == cli_files[1]
    assert result.stats["complete"] and len(result.rows) == RUNS
    assert result.stats["landed"] == RUNS, "the paper's robustness runs all land"


def test_a_ray_campaign_on_two_workers_writes_the_clis_files(cli_files, tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        result = run("paper-robustness", executor="ray", runs=RUNS, out=tmp_path)
    finally:
        ray.shutdown()
    assert len(result.worker_pids) == 2 and os.getpid() not in result.worker_pids
    assert result.runs_csv == cli_files[0]
    assert result.stats_json == cli_files[1]


def test_a_campaign_run_is_a_scenario_and_a_campaign_pickles():
    campaign = Campaign("paper-robustness", runs=3, seed=5)
    assert (campaign.name, campaign.runs, campaign.seed) == ("paper-robustness", 3, 5)
    again = pickle.loads(pickle.dumps(campaign))
    assert again.run_one(1) == campaign.run_one(1)
    scenario = campaign.scenario(1)
    drawn = dict(o.split("=", 1) for o in scenario.overrides)
    assert set(k for k, _ in campaign.inputs) <= set(drawn) and "seed" in drawn
    # The run's row is what landing its scenario gives.
    row = dict(campaign.run_one(1))
    summary = deckland.land(scenario).summary
    assert float(row["touchdown_time_s"]) == summary["touchdown_time_s"]
    assert row["outcome"] == summary["outcome"]


def test_bad_campaigns_are_value_errors():
    with pytest.raises(ValueError, match="no-such-campaign"):
        Campaign("no-such-campaign")
    with pytest.raises(ValueError):
        Campaign("paper-robustness", runs=0)
    with pytest.raises(ValueError, match="not a directory"):
        run("paper-robustness", runs=1, out=__file__)
    with pytest.raises(ValueError, match="executor"):
        run("paper-robustness", runs=1, executor="dask")
    campaign = Campaign("paper-robustness", runs=2)
    with pytest.raises(ValueError, match="run"):
        campaign.files([[("landed", "true")]])
    # A partial table is marked incomplete.
    _, stats = campaign.files([campaign.run_one(0)])
    assert json.loads(stats)["complete"] is False
