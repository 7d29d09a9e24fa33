"""Campaign scaling on this machine (the README's figures; docs/campaigns.md): one campaign of
2 cases × 8 seeds (point-mass truth, the paper's filters) run with 1 and with 2 LocalCluster
workers into fresh folders, interleaved over repeats, then re-run into a finished folder.
Reported (medians): wall times, parallel efficiency wall(1) / (2 wall(2)), the engine's
overhead per run — the workers' busy time outside the runs and outside the cluster's fixed
start and stop, over the number of runs — as a fraction of a run's own mean time, and the
re-run's wall time.

With ``--whole-command``: the commands as a user types them instead, each a fresh process
timed from outside (its imports, the cluster's start and the workers' warm-up, the report
and its plots included), interleaved over repeats: ``testbed campaign`` of ``paper-tip`` ×
``--seeds`` seeds of ``--duration`` s (defaults here 8 and 20) on 1 and on 2 workers — the
parallel efficiency of the whole command, and its serial part (the wall time outside the
campaign's own, which the command prints; for a new campaign of several runs that own time
includes the wait for the campaign's resolution in a fork of the warmed process, which
overlaps the cluster's start) — and a 1-run campaign against the same
``testbed run`` (with its plots); beside them, in each repeat, this machine's own
two-process scaling (``machine_scaling``: a pure-Python loop in 1 and in 2 fresh
processes), the ceiling of any 2-worker efficiency on it at that moment.

    python scripts/bench_campaign.py [--seeds 8] [--duration 30] [--repeats 3] [--json]
    python scripts/bench_campaign.py --whole-command [--seeds 8] [--duration 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from testbed.experiment.campaign import campaign_client, load_campaign, run_campaign


def campaign_file(folder: Path, seeds: int, duration: float) -> Path:
    p = folder / "bench.toml"
    p.write_text(f'scenario = ["flyable-tip", "flyable-hole"]\nseeds = {seeds}\n'
                 f'[overrides]\n"simulation.duration_s" = {duration}\n')  # fmt: skip
    return p


def cluster_fixed(workers: int) -> float:
    """Wall time to start a warmed LocalCluster with its client and to stop it: the fixed
    cost of a campaign call, as run_campaign pays it."""
    t0 = time.perf_counter()
    with campaign_client(workers) as (client, _):
        client.wait_for_workers(workers)  # the workers start (and warm) in the background
    return time.perf_counter() - t0


def _command(args: list[str]) -> tuple[float, float | None]:
    """(wall time of a fresh ``testbed`` process, the campaign's own wall time it prints, or
    None for a run); raises if the command fails."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "testbed.cli", *args], capture_output=True,
                          text=True, check=False)  # fmt: skip
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"testbed {' '.join(args)} failed: {done.stderr[-2000:]}")
    own = re.search(r"run now \(\d+ did not complete\) in ([0-9.]+) s;", done.stdout)
    return wall, float(own.group(1)) if own else None


# a CPU-bound pure-Python loop of about a second: what two processes on this machine's
# cores can do at best side by side (the ceiling of a 2-worker efficiency, measured beside it)
_SPIN = "s = 0\nfor i in range(20_000_000):\n    s += i * i"


def machine_scaling() -> float:
    """This machine's own two-process scaling, now: the wall time of one fresh process
    running ``_SPIN`` over that of two running it side by side (1.0: two full cores)."""
    walls = []
    for n in (1, 2):
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", _SPIN]) for _ in range(n)]
        for proc in procs:
            proc.wait()
        walls.append(time.perf_counter() - t0)
    return walls[0] / walls[1]


def whole_command(seeds: int, duration: float, repeats: int) -> dict:
    """The whole-command figures of the module docstring (medians of interleaved repeats)."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = {}
        for n in (seeds, 1):
            files[n] = folder / f"c{n}.toml"
            files[n].write_text(f'scenario = "paper-tip"\nseeds = {n}\n[overrides]\n'
                                f'"simulation.duration_s" = {duration}\n')  # fmt: skip
        cases = {
            "campaign, 1 worker": ["campaign", str(files[seeds]), "--workers", "1", "--quiet"],
            "campaign, 2 workers": ["campaign", str(files[seeds]), "--workers", "2", "--quiet"],
            "1-run campaign": ["campaign", str(files[1]), "--quiet"],
            "testbed run": ["run", "paper-tip", "--duration", str(duration)],
        }
        _command([*cases["campaign, 2 workers"], "--out", str(folder / "warm")])
        walls: dict[str, list[float]] = {k: [] for k in cases}
        own: dict[str, list[float]] = {k: [] for k in cases}
        scaling = []
        for r in range(repeats):  # interleaved, so that the VM's drift cancels
            scaling.append(machine_scaling())
            for k, (name, args) in enumerate(cases.items()):
                w, o = _command([*args, "--out", str(folder / f"{r}-{k}")])  # a fresh folder
                walls[name].append(w)
                if o is not None:
                    own[name].append(o)
    med = {k: statistics.median(v) for k, v in walls.items()}
    pairs = zip(walls["campaign, 1 worker"], walls["campaign, 2 workers"], strict=True)
    return {
        "seeds": seeds, "duration_s": duration, "repeats": repeats, "wall_median_s": med,
        "wall_all_s": walls,
        "serial_median_s": {k: statistics.median(w - o for w, o in zip(walls[k], v, strict=True))
                            for k, v in own.items() if v},
        "parallel_efficiency": statistics.median(a / (2.0 * b) for a, b in pairs),
        "machine_two_process_scaling": statistics.median(scaling),
        "machine_two_process_scaling_all": scaling,
        "one_run_campaign_minus_run_s": statistics.median(
            a - b for a, b in zip(walls["1-run campaign"], walls["testbed run"], strict=True)),
    }  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--duration", type=float, default=None, help="s (default 30; 20 with "
                   "--whole-command)")  # fmt: skip
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats (medians)")
    p.add_argument("--whole-command", action="store_true")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    if a.whole_command:
        fig = whole_command(a.seeds, a.duration or 20.0, a.repeats)
        if a.json:
            print(json.dumps(fig, indent=1))
            return 0
        m, ser = fig["wall_median_s"], fig["serial_median_s"]
        print(f"whole commands, {a.seeds} paper-tip runs of {fig['duration_s']:g} s, medians of "
              f"{a.repeats} interleaved repeats")  # fmt: skip
        for k, v in m.items():
            extra = f" (outside the campaign's own wall time {ser[k]:.1f} s)" if k in ser else ""
            print(f"  {k:<20} {v:6.1f} s{extra}")
        print(
            f"parallel efficiency of the whole command {fig['parallel_efficiency']:.1%}; "
            f"1-run campaign - testbed run {fig['one_run_campaign_minus_run_s']:+.1f} s"
        )
        print(f"this machine's own two-process scaling in the same run (a pure-Python loop "
              f"in 1 and 2 fresh processes): {fig['machine_two_process_scaling']:.1%}")  # fmt: skip
        return 0
    a.duration = a.duration or 30.0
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
