"""The names of a run's files (docs/simulation.md, "Outputs"): one table, one CSV file."""

from __future__ import annotations

# the plots a run draws (``<name>.png``; theta only with a damage-size filter, moments
# only with F3, envelope only with the live envelope)
PLOT_NAMES = (
    "inputs",
    "states",
    "state_errors",
    "forces",
    "theta",
    "moments",
    "circulation",
    "envelope",
)


def safe_label(label: str) -> str:
    """A filter label as it appears in file and column names: characters other than
    letters, digits, - and _ become _."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)


def table_file(table: str) -> str:
    """The CSV file name of a run table: ``truth.csv``, ``measurements.csv``,
    ``estimates_<label>.csv`` for the table ``estimates/<label>``, ``envelope_<label>.csv``
    for ``envelope/<label>``."""
    for kind in ("estimates", "envelope"):
        if table.startswith(f"{kind}/"):
            return f"{kind}_{safe_label(table[len(kind) + 1 :])}.csv"
    return table + ".csv"
