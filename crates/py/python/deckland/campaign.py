"""Campaigns from Python: a campaign's runs on this process or on a Ray cluster, written as the
same `runs.csv` and `stats.json` bytes as `deckland campaign`.

    >>> from deckland.campaign import run
    >>> result = run("paper-robustness", executor="ray", runs=100, out="out/robustness")
    >>> result.stats["success_rate"]

Each run is `Campaign.run_one(i)`: its draws come from the campaign seed and `i` alone, so it
does not matter which worker runs it or in what order; the rows are sorted by index.
"""

import json
import os
import sys
from pathlib import Path
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Set, Tuple, Union

from ._deckland import Campaign

__all__ = ["Campaign", "CampaignResult", "run"]

Rows = List[List[Tuple[str, str]]]


class CampaignResult(NamedTuple):
    """A finished campaign: its rows (as `Campaign.run_one` gives them, by run index), the
    bytes of `runs.csv`, the text of `stats.json` and its statistics parsed, and the process
    ids of the workers that ran it."""

    rows: Rows
    runs_csv: bytes
    stats_json: str
    stats: Dict[str, Any]
    worker_pids: Set[int]


def _run_batch(campaign: Campaign, indices: Sequence[int]) -> Tuple[Rows, int]:
    return [campaign.run_one(i) for i in indices], os.getpid()


def _batches(runs: int, workers: int) -> List[List[int]]:
    """Runs in batches of a few, about four per worker: few tasks, and balanced."""
    size = max(1, runs // (4 * max(1, workers)))
    return [list(range(start, min(start + size, runs))) for start in range(0, runs, size)]


def _progress(campaign: Campaign, done: int, landed: int, show: bool) -> None:
    if show:
        end = "\n" if done == campaign.runs else ""
        print(f"\rcampaign {campaign.name}: {done}/{campaign.runs} runs, {landed} landed", end=end,
              file=sys.stderr, flush=True)


def _landed(rows: Rows) -> int:
    return sum(1 for cells in rows if ("landed", "true") in cells)


def run(
    campaign: Union[str, os.PathLike, Campaign],
    executor: str = "serial",
    out: Optional[Union[str, os.PathLike]] = None,
    runs: Optional[int] = None,
    seed: Optional[int] = None,
    progress: bool = False,
) -> CampaignResult:
    """Runs every run of `campaign` (a file, a built-in name or a `Campaign`; `runs` and `seed`
    replace the file's) and, with `out`, writes `out/runs.csv` and `out/stats.json`.

    `executor="serial"` runs them here, one after another; `"ray"` as Ray tasks on the cluster
    `ray.init()` connects to (a local one with this machine's cores if Ray is not yet
    initialised). `progress=True` shows the count on stderr.
    """
    if isinstance(campaign, Campaign):
        if runs is not None or seed is not None:
            raise ValueError("give runs and seed to Campaign(...), not with a Campaign")
    else:
        campaign = Campaign(campaign, runs=runs, seed=seed)
    if executor not in ("serial", "ray"):
        raise ValueError(f"executor must be 'serial' or 'ray', not {executor!r}")
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        if out_dir.exists() and not out_dir.is_dir():
            raise ValueError(f"out: {out_dir} is a file, not a directory")
        out_dir.mkdir(parents=True, exist_ok=True)

    rows: Rows = []
    pids: Set[int] = set()
    if executor == "serial":
        landed = 0
        for i in range(campaign.runs):
            rows.append(campaign.run_one(i))
            landed += _landed(rows[-1:])
            _progress(campaign, len(rows), landed, progress)
        pids.add(os.getpid())
    else:
        rows, pids = _run_on_ray(campaign, progress)

    runs_csv, stats_json = campaign.files(rows)
    if out_dir is not None:
        # stats.json last: it says the campaign is complete.
        _write(out_dir / "runs.csv", runs_csv)
        _write(out_dir / "stats.json", stats_json.encode())
    rows.sort(key=lambda cells: int(dict(cells)["run"]))
    return CampaignResult(rows, runs_csv, stats_json, json.loads(stats_json), pids)


def _write(path: Path, data: bytes) -> None:
    """Through a temporary and a rename: never a half-written file."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_bytes(data)
    os.replace(temporary, path)


def _run_on_ray(campaign: Campaign, progress: bool) -> Tuple[Rows, Set[int]]:
    try:
        import ray
    except ImportError as error:
        raise ImportError("executor='ray' needs Ray: pip install 'ray[default]'") from error
    if not ray.is_initialized():
        ray.init()
    workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
    remote = ray.remote(_run_batch)
    shared = ray.put(campaign)
    pending = [remote.remote(shared, batch) for batch in _batches(campaign.runs, workers)]
    rows: Rows = []
    pids: Set[int] = set()
    landed = 0
    while pending:
        finished, pending = ray.wait(pending, num_returns=1)
        batch, pid = ray.get(finished[0])
        rows.extend(batch)
        pids.add(pid)
        landed += _landed(batch)
        _progress(campaign, len(rows), landed, progress)
    return rows, pids
