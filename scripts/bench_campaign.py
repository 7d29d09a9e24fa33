"""Campaign scaling on this machine (the README's figures; docs/campaigns.md): one campaign of
2 cases × 8 seeds (point-mass truth, the paper's filters) run with 1 and with 2 LocalCluster
workers into fresh folders, interleaved over repeats, then re-run into a finished folder.
Reported (medians): wall times, parallel efficiency wall(1) / (2 wall(2)), the engine's
overhead per run — the workers' busy time outside the runs and outside the cluster's fixed
start and stop, over the number of runs — as a fraction of a run's own mean time, and the
re-run's wall time.

    python scripts/bench_campaign.py [--seeds 8] [--duration 30] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from testbed.experiment.campaign import load_campaign, run_campaign, start_client


def campaign_file(folder: Path, seeds: int, duration: float) -> Path:
    p = folder / "bench.toml"
    p.write_text(f'scenario = ["flyable-tip", "flyable-hole"]\nseeds = {seeds}\n'
                 f'[overrides]\n"simulation.duration_s" = {duration}\n')  # fmt: skip
    return p


def cluster_fixed(workers: int) -> float:
    """Wall time to start a warmed LocalCluster with its client and to stop it: the fixed
    cost of a campaign call, as run_campaign pays it."""
    t0 = time.perf_counter()
    client, cluster = start_client(workers)
    client.wait_for_workers(workers)  # the workers start (and warm) in the background
    client.close()
    cluster.close()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats (medians)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    samples: dict[int, list[dict]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        camp = load_campaign(campaign_file(folder, a.seeds, a.duration))
        run_campaign(camp, folder / "warm", workers=2)  # numba's caches, the file cache
        for r in range(a.repeats):  # interleaved, so that the VM's drift cancels
            for workers in (1, 2):
                out = run_campaign(camp, folder / f"w{workers}-{r}", workers=workers)
                rows = pd.read_parquet(out.results)
                samples[workers].append({"wall_s": out.wall_s, "runs": out.ran,
                                         "run_wall_sum_s": float(rows["wall_s"].sum()),
                                         "fixed_s": cluster_fixed(workers)})  # fmt: skip
        rerun = run_campaign(camp, folder / "w2-0", workers=2)

    def med(w: int, key: str) -> float:
        return statistics.median(s[key] for s in samples[w])

    res = {w: {k: med(w, k) for k in ("wall_s", "run_wall_sum_s")} | {"runs": a.seeds * 2}
           for w in (1, 2)}  # fmt: skip
    start = {w: med(w, "fixed_s") for w in (1, 2)}
    eff = statistics.median(s1["wall_s"] / (2.0 * s2["wall_s"])
                            for s1, s2 in zip(samples[1], samples[2], strict=True))  # fmt: skip
    n = res[1]["runs"]
    mean_run = res[1]["run_wall_sum_s"] / n
    fig = {
        "runs": n,
        "wall_1_s": res[1]["wall_s"],
        "wall_2_s": res[2]["wall_s"],
        "parallel_efficiency": eff,
        "repeats": a.repeats,
        "mean_run_s": mean_run,
        "cluster_start_s": start,
        # busy worker time outside the runs, per run, after the cluster's start-up
        "overhead_per_run_s": {
            w: (w * (res[w]["wall_s"] - start[w]) - res[w]["run_wall_sum_s"]) / n for w in (1, 2)
        },
        "rerun_wall_s": rerun.wall_s,
        "rerun_fraction_of_first": rerun.wall_s / res[2]["wall_s"],
    }
    fig["overhead_fraction_of_run"] = {w: v / mean_run for w, v in
                                       fig["overhead_per_run_s"].items()}  # fmt: skip
    if a.json:
        print(json.dumps(fig, indent=1))
        return 0
    print(f"{n} runs of {mean_run:.2f} s (mean, each run's own wall time); medians of "
          f"{a.repeats} interleaved repeats")  # fmt: skip
    print(f"wall: 1 worker {fig['wall_1_s']:.1f} s, 2 workers {fig['wall_2_s']:.1f} s -> "
          f"parallel efficiency {fig['parallel_efficiency']:.1%}")  # fmt: skip
    for w in (1, 2):
        print(f"{w} worker(s): cluster start and stop {start[w]:.2f} s; engine overhead per run "
              f"{fig['overhead_per_run_s'][w] * 1e3:.0f} ms = "
              f"{fig['overhead_fraction_of_run'][w]:.1%} of a run")  # fmt: skip
    print(f"re-run (all done): {rerun.wall_s:.2f} s = {fig['rerun_fraction_of_first']:.1%} "
          "of the first 2-worker wall time")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
