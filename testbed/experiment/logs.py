"""What a run writes as it goes (docs/simulation.md, "Outputs"): the sinks attached to the
run loop, and the CSV writer they use.

The loop keeps every table in memory (the :class:`~testbed.experiment.result.RunResult`); a
sink sees the same tables opened, each row as it is made, each time step, and the finished
result. :class:`RunDirectory` streams the tables to CSV as the run goes (an interrupted run
keeps its rows), lists the run's files in ``summary.json`` from the start, and at the end
writes ``circulation_final.csv``, the PNG plots and the summary; :class:`ProgressSink` is
the progress bar.

Column names carry their SI unit (``V_mps``, ``gamma_rad``, ``L_N``); every table has a
``t`` column in seconds. CSV values are written with 12 significant digits.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from fnmatch import fnmatch
from pathlib import Path

import pandas as pd

from testbed.common.errors import InputError
from testbed.common.jsonio import write_json
from testbed.experiment.names import PLOT_NAMES, table_file
from testbed.experiment.result import RunResult


class CsvLog:
    """One CSV file with a fixed header, flushed every ``flush_every`` rows (None: only when
    :meth:`flush` is called) and on close, which an interrupted run still reaches."""

    def __init__(self, path: Path, columns: Sequence[str], flush_every: int | None = 20):
        self.path = Path(path)
        self.columns = list(columns)
        self.flush_every = flush_every
        self._pending = 0
        # one C-level format per row: 12 significant digits, ints and bools as integers
        self._line = ",".join(["%.12g"] * len(self.columns)) + "\n"
        self._f = self.path.open("w", encoding="utf-8", newline="")
        self._f.write(",".join(self.columns) + "\n")
        self._f.flush()

    def write(self, row: Sequence[float]) -> None:
        if len(row) != len(self.columns):
            raise ValueError(f"{self.path.name}: row of {len(row)} values for "
                             f"{len(self.columns)} columns")  # fmt: skip
        self._f.write(self._line % tuple(row))
        if self.flush_every is not None:
            self._pending += 1
            if self._pending >= self.flush_every:
                self.flush()

    def flush(self) -> None:
        self._f.flush()
        self._pending = 0

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_frame(path: Path, frame: pd.DataFrame) -> None:
    """A whole table to a CSV file in the logs' format (12 significant digits)."""
    with CsvLog(path, list(frame.columns)) as log:
        for row in frame.itertuples(index=False):
            log.write(row)


class RunSink:
    """Something attached to the run loop; every method does nothing unless overridden."""

    def open(self, table: str, columns: Sequence[str]) -> Callable[[list], None] | None:
        """A table starts (``truth``, ``measurements``, ``estimates/<label>``); return the
        function to call with each of its rows as soon as it is made (None: not needed)."""
        return None

    def step(self) -> None:
        """One truth time step done."""

    def flush(self) -> None:
        """A measurement step is complete: make what was written so far durable."""

    def close(self, result: RunResult | None) -> None:
        """The run is over: the finished result, or None if it failed with an exception."""


SUMMARY = "summary.json"
# every name a run or a comparison may write (a foreign file by one of these names is never
# overwritten, even with force)
RUN_FILE_PATTERNS = ("truth.csv", "measurements.csv", "estimates_*.csv", "circulation_final.csv",
                     "differences.csv", "*.png", SUMMARY)  # fmt: skip


def claim_directory(out_dir: Path, force: bool = False) -> None:
    """Make ``out_dir`` this run's: create it, check it can be written, and remove exactly
    the files an earlier run there listed in its ``summary.json`` (a killed run's summary
    lists them too: it is written when the run starts). Files no run wrote are never
    touched; if there are any, the folder is used only with ``force``. InputError naming
    the folder and the files otherwise."""
    if not str(out_dir).strip():
        raise InputError("output folder: empty path")
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError("output folder: exists and is not a folder", out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".testbed-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"output folder: cannot write there ({exc.strerror or exc})",
                         out_dir) from None  # fmt: skip
    listed: set[str] = set()
    previous = out_dir / SUMMARY
    if previous.is_file():
        try:
            listed = {str(f) for f in json.loads(previous.read_text(encoding="utf-8"))["files"]}
        except (OSError, ValueError, KeyError, TypeError):
            listed = set()  # not a run's summary: it counts as a foreign file below
        else:
            listed.add(SUMMARY)
    present = {p.name + ("/" if p.is_dir() else "") for p in out_dir.iterdir()}
    foreign = sorted(present - listed)
    clash = [f for f in foreign if any(fnmatch(f, pattern) for pattern in RUN_FILE_PATTERNS)]
    if clash:
        raise InputError(f"output folder holds {', '.join(clash[:6])}, which no run wrote but a "
                         "run would overwrite: move them or choose another folder (--force "
                         "keeps foreign files, it does not overwrite them)", out_dir)  # fmt: skip
    if foreign and not force:
        shown = ", ".join(foreign[:6]) + (
            f" and {len(foreign) - 6} more" if len(foreign) > 6 else ""
        )
        raise InputError(f"output folder holds files no run wrote ({shown}); choose another "
                         "folder, or use --force (force=True) to run there anyway (those "
                         "files are left untouched)", out_dir)  # fmt: skip
    for name in sorted(listed & present):
        if not name.endswith("/"):
            (out_dir / name).unlink(missing_ok=True)


class RunDirectory(RunSink):
    """A run's output folder (docs/simulation.md, "Outputs"): claims it
    (:func:`claim_directory`), streams every table to ``<table>.csv`` (flushed at every
    measurement step, so a killed run loses at most the current step's rows), keeps a
    ``summary.json`` listing the run's files from the start (status ``running`` until the
    end), and at the end writes the final circulations, the plots (``plots``) and the
    summary."""

    def __init__(self, out_dir: Path, plots: bool = True, force: bool = False):
        self.out_dir = Path(out_dir)
        claim_directory(self.out_dir, force)
        self.plots = plots
        self.logs: dict[str, CsvLog] = {}
        self.files: list[str] = [SUMMARY]
        self._write_stub()

    def _write_stub(self) -> None:
        write_json(self.out_dir / SUMMARY, {"status": "running", "files": self.files})

    def open(self, table: str, columns: Sequence[str]) -> Callable[[list], None]:
        name = table_file(table)
        self.files.append(name)
        self._write_stub()
        log = self.logs[table] = CsvLog(self.out_dir / name, columns, flush_every=None)
        return log.write

    def flush(self) -> None:
        for log in self.logs.values():
            log.flush()

    def close(self, result: RunResult | None) -> None:
        for log in self.logs.values():
            log.close()
        if result is None:
            return
        circ = result.circulation
        planned = ["circulation_final.csv"] if len(circ) else []
        if self.plots and result.estimates:
            planned += [f"{name}.png" for name in PLOT_NAMES]
        self.files += planned
        self._write_stub()  # listed before they exist: a crash while drawing leaves no stranger
        if len(circ):
            write_frame(self.out_dir / "circulation_final.csv", circ)
        if self.plots and result.estimates:
            from testbed.experiment.plots import plot_run  # matplotlib only when drawing

            drawn = {p.name for p in plot_run(result, self.out_dir)}
            self.files = [f for f in self.files if not f.endswith(".png") or f in drawn]
        result.summary["files"] = sorted(set(self.files))
        write_json(self.out_dir / SUMMARY, result.summary)


class ProgressSink(RunSink):
    """A tqdm progress bar over the truth steps (on standard error)."""

    def __init__(self, total: int, desc: str):
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", desc=desc)

    def step(self) -> None:
        self.bar.update(1)

    def close(self, result: RunResult | None) -> None:
        self.bar.close()
