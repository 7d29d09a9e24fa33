"""What a run writes as it goes (docs/simulation.md, "Outputs"): the sinks attached to the
run loop, and the CSV writer they use.

The loop keeps every table in memory (the :class:`~testbed.experiment.result.RunResult`); a
sink sees the same tables opened, each row as it is made, each time step, and the finished
result. :class:`CsvSink` streams the tables to CSV as the run goes (an interrupted run
keeps its rows) and writes ``circulation_final.csv`` and ``summary.json`` at the end;
:class:`PlotSink` draws the PNG plots; :class:`ProgressSink` is the progress bar.

Column names carry their SI unit (``V_mps``, ``gamma_rad``, ``L_N``); every table has a
``t`` column in seconds. CSV values are written with 12 significant digits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from testbed.common.jsonio import write_json
from testbed.experiment.result import RunResult, table_file


class CsvLog:
    """One CSV file with a fixed header, flushed every ``flush_every`` rows (and on close,
    which an interrupted run still reaches), so a killed process loses at most that many."""

    def __init__(self, path: Path, columns: Sequence[str], flush_every: int = 20):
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
        self._pending += 1
        if self._pending >= self.flush_every:
            self._f.flush()
            self._pending = 0

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> CsvLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RunSink:
    """Something attached to the run loop; every method does nothing unless overridden."""

    def open(self, table: str, columns: Sequence[str]) -> Callable[[list], None] | None:
        """A table starts (``truth``, ``measurements``, ``estimates/<label>``); return the
        function to call with each of its rows as soon as it is made (None: not needed)."""
        return None

    def step(self) -> None:
        """One truth time step done."""

    def close(self, result: RunResult | None) -> None:
        """The run is over: the finished result, or None if it failed with an exception."""


class CsvSink(RunSink):
    """Streams every table to ``<out_dir>/<table>.csv``; at the end writes the final
    circulations and ``summary.json``."""

    def __init__(self, out_dir: Path):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.logs: dict[str, CsvLog] = {}

    def open(self, table: str, columns: Sequence[str]) -> Callable[[list], None]:
        log = self.logs[table] = CsvLog(self.out_dir / table_file(table), columns)
        return log.write

    def close(self, result: RunResult | None) -> None:
        for log in self.logs.values():
            log.close()
        if result is None:
            return
        circ = result.circulation
        with CsvLog(self.out_dir / "circulation_final.csv", list(circ.columns)) as log:
            for row in circ.itertuples(index=False):
                log.write(row)
        write_json(self.out_dir / "summary.json", result.summary)


class PlotSink(RunSink):
    """Draws the run's plots (:func:`testbed.experiment.plots.plot_run`) into ``out_dir``
    at the end, when there are estimates to show."""

    def __init__(self, out_dir: Path):
        self.out_dir = Path(out_dir)

    def close(self, result: RunResult | None) -> None:
        if result is not None and result.estimates:
            from testbed.experiment.plots import plot_run  # matplotlib only when drawing

            plot_run(result, self.out_dir)


class ProgressSink(RunSink):
    """A tqdm progress bar over the truth steps (on standard error)."""

    def __init__(self, total: int, desc: str):
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", desc=desc)

    def step(self) -> None:
        self.bar.update(1)

    def close(self, result: RunResult | None) -> None:
        self.bar.close()
