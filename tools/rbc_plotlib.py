"""Helpers shared by the plotting scripts of rbcflow run folders."""
import csv
from pathlib import Path


def read_csv(path: Path) -> dict:
    """A numeric CSV with a header row as {column: [values]}."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}
