"""Reading run and study folders written by rbcflow (either method)."""
import csv
import json
import tomllib
import xml.etree.ElementTree as ET
from functools import cached_property
from pathlib import Path

import numpy as np

from ._errors import Error


def _read_csv(path):
    """A CSV with a header row as a dict of float arrays keyed by column name."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise Error(f"{path}: empty file (no header row)")
    header, body = rows[0], [r for r in rows[1:] if r]
    try:
        data = np.array(body, dtype=float).reshape(len(body), len(header))
    except ValueError as e:
        raise Error(f"{path}: not a numeric table ({e})") from None
    return {name: data[:, k].copy() for k, name in enumerate(header)}


def _shapes(path):
    """shapes.csv (t_s, node, x_m, y_m) as {t: n x 2 array}, in time order."""
    if not path.exists():
        return {}
    c = _read_csv(path)
    out = {}
    for t in np.unique(c["t_s"]):
        sel = c["t_s"] == t
        order = np.argsort(c["node"][sel])
        out[float(t)] = np.column_stack([c["x_m"][sel][order], c["y_m"][sel][order]])
    return out


def _snapshots(xdmf):
    """(time, HDF5 file) of each snapshot listed in a fields.xdmf, in time order."""
    tree = ET.parse(xdmf)
    out = []
    for grid in tree.getroot().iter("Grid"):
        time = grid.find("Time")
        if time is None:
            continue
        item = grid.find("Geometry/DataItem")
        if item is None or item.text is None:
            continue
        out.append((float(time.get("Value")), item.text.strip().split(":")[0]))
    return sorted(out)


class Fields(dict):
    """One snapshot's arrays (HDF5 dataset name -> numpy array), with `time` (s), `file`,
    `units` (dataset name -> its `units` attribute: "m", "m/s", "Pa" ...) and `attributes`
    (the file's root: method, case text, rbcflow_version, rbcflow_commit)."""

    def __init__(self, time, file, arrays, units, attributes):
        super().__init__(arrays)
        self.time = time
        self.file = file
        self.units = units
        self.attributes = attributes


class Run:
    """One run folder: summary.json, case.used.toml, timeseries.csv, shapes and fields."""

    def __init__(self, path):
        self.path = Path(path)
        summary = self.path / "summary.json"
        case = self.path / "case.used.toml"
        if not case.exists():
            raise Error(f"{self.path}: not an rbcflow run folder (no case.used.toml)")
        #: False while the run is going or after it was killed: summary.json is written last.
        self.complete = summary.exists()
        self.summary = json.loads(summary.read_text()) if self.complete else {}
        with open(case, "rb") as f:
            self.case = tomllib.load(f)

    @property
    def method(self):
        """"sph" or "ib" (from summary.json; a run still going is guessed from its files)."""
        if "method" in self.summary:
            return self.summary["method"]
        return "ib" if any(self.path.glob("*.pvtu")) else "sph"

    @property
    def name(self):
        return self.case.get("case", {}).get("name", self.path.name)

    @cached_property
    def timeseries(self):
        """timeseries.csv: {column: array}; columns as the file names them (t_s, di, u_cell_mps ...)."""
        return _read_csv(self.path / "timeseries.csv")

    @cached_property
    def cells(self):
        """cells.csv of a multi-cell run as {column: array}, or None for a one-cell run."""
        cells = self.path / "cells.csv"
        return _read_csv(cells) if cells.exists() else None

    @cached_property
    def shapes(self):
        """{t: nodes (n x 2, m)} at the case's output.shape_times (shapes.csv)."""
        return _shapes(self.path / "shapes.csv")

    @property
    def throat_shape(self):
        """(t, nodes) when the centroid passed the throat's middle, or None."""
        s = _shapes(self.path / "throat_shape.csv")
        return next(iter(s.items())) if s else None

    def snapshot_times(self):
        """The times of the field snapshots (fields.xdmf), in order."""
        xdmf = self.path / "fields.xdmf"
        return [t for t, _ in _snapshots(xdmf)] if xdmf.exists() else []

    def fields(self, t):
        """The snapshot nearest time t (s): {dataset: array} with .time and .file.

        SPH: position (n x 3), velocity, density, pressure, kind ... per particle;
        IB: nodes (n x 2), cells, velocity, pressure per mesh node (deal.II's HDF5).
        """
        import h5py

        xdmf = self.path / "fields.xdmf"
        if not xdmf.exists():
            raise Error(f"{self.path}: no field snapshots (no fields.xdmf)")
        snaps = _snapshots(xdmf)
        if not snaps:
            raise Error(f"{xdmf}: lists no snapshot")
        time, name = min(snaps, key=lambda s: abs(s[0] - t))
        file = self.path / name
        def text(v):
            return v.decode() if isinstance(v, bytes) else v

        with h5py.File(file, "r") as h:
            sets = [k for k in h.keys() if isinstance(h[k], h5py.Dataset)]
            arrays = {k: h[k][()] for k in sets}
            units = {k: text(h[k].attrs["units"]) for k in sets if "units" in h[k].attrs}
            attrs = {k: text(v) for k, v in h.attrs.items()}
        return Fields(time, file, arrays, units, attrs)

    def __repr__(self):
        state = self.summary.get("status", "incomplete")
        return f"rbcflow.Run({str(self.path)!r}, method={self.method!r}, {state})"


class Study:
    """A study folder (study.json): one Run per value of the varied key."""

    def __init__(self, path):
        self.path = Path(path)
        self.summary = json.loads((self.path / "study.json").read_text())
        self.parameter = self.summary["parameter"]
        self.values = list(self.summary["values"])
        self.runs = [Run(self.path / Path(d).name) for d in self.summary["runs"]]

    def __len__(self):
        return len(self.runs)

    def __iter__(self):
        return iter(self.runs)

    def __getitem__(self, key):
        """A run by position or by its value as the case wrote it ("5e-9 J/m")."""
        if isinstance(key, int):
            return self.runs[key]
        if key in self.values:
            return self.runs[self.values.index(key)]
        raise KeyError(f"{self.path}: the study over {self.parameter} has no value {key!r} (values: {self.values})")

    def items(self):
        return zip(self.values, self.runs)

    def __repr__(self):
        return f"rbcflow.Study({str(self.path)!r}, {self.parameter} over {self.values})"


def load(path):
    """A Run (a folder with case.used.toml) or a Study (a folder with study.json)."""
    p = Path(path)
    if (p / "study.json").exists():
        return Study(p)
    if (p / "case.used.toml").exists():
        return Run(p)
    if not p.exists():
        raise Error(f"{p}: no such folder")
    raise Error(f"{p}: neither a run folder (case.used.toml) nor a study folder (study.json)")
