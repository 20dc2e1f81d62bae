"""Sweep tables on disk: one CSV row per point, flushed as it lands, Parquet beside.

The CSV is the log: every row is written with one ``write`` of a whole line and
flushed, so a sweep killed at any moment leaves a file that is valid up to its last
complete row (a torn last line is cut off when the file is opened again). The Parquet
file is rebuilt from the CSV, never appended to. Each row carries the model, the engine
and every parameter value, so a row says by itself which point it is: that is what
resuming matches on, and what refuses a file made with other fixed parameters.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os

from reference_solver.params import Params

#: Columns that are text; the others are numbers (empty = missing).
TEXT_COLUMNS = ("model", "engine", "method", "friction", "status", "failure_reason",
                "failure_detail", "multipliers", "flags")
#: slide_distance: mean over the gait's steps of the distance its feet slid [m].
RESULT_COLUMNS = ("status", "failure_reason", "failure_detail", "T", "S", "V",
                  "dls_fraction", "slide_distance", "period", "floquet_max", "multipliers",
                  "sr", "flags", "wall_time_s")
EDGE_COLUMNS = ("axis", "value", "kind", "side", "detail")
EDGE_TEXT = ("model", "engine", "friction", "axis", "kind", "side", "detail")
#: Status of a point whose engine raised instead of returning a result.
STATUS_ERROR = "error"


class StoreError(Exception):
    """The output file cannot be used for this study (other model, engine, params)."""


def param_names(model: str) -> list[str]:
    return list(Params().as_dict(model))


def study_columns(model: str, results) -> list[str]:
    """A study table's header (basin, MFPT trials and summaries): which walker, engine
    and friction law, the study's ``results``, then every parameter of ``model``."""
    return ["model", "engine", "friction", *results, *param_names(model)]


def row_columns(model: str) -> list[str]:
    return ["model", "engine", "method", "friction", *param_names(model), *RESULT_COLUMNS]


def edge_columns(model: str) -> list[str]:
    return ["model", "engine", "friction", *param_names(model), *EDGE_COLUMNS]


def point_key(model: str, engine: str, values: dict) -> tuple:
    """A point's identity: model, engine and the full parameter values."""
    return (model, engine) + tuple(float(values[n]) for n in param_names(model))


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def result_row(model: str, engine: str, method: str, p: Params, result=None,
               error: str | None = None, friction: str = "no_slip") -> dict:
    """The table row of one point from its GaitResult (or the error it raised) under
    the friction law ``friction``."""
    row = {"model": model, "engine": engine, "method": method, "friction": friction,
           **p.as_dict(model)}
    row.update({c: None for c in RESULT_COLUMNS})
    if result is None:
        row.update(status=STATUS_ERROR, failure_reason="exception",
                   failure_detail=_one_line(error or ""))
        return row
    row["status"] = result.status
    row["wall_time_s"] = result.wall_time_s
    if result.failure is not None:
        row["failure_reason"] = result.failure.reason
        row["failure_detail"] = _one_line(result.failure.detail)
    if result.steps:
        total_t = sum(s.T for s in result.steps)
        row.update(T=result.step_period, S=result.step_length, V=result.speed,
                   dls_fraction=sum(s.dls_fraction * s.T for s in result.steps) / total_t,
                   period=result.period)
        slides = [s.slide_distance for s in result.steps if s.slide_distance is not None]
        if slides:
            row["slide_distance"] = sum(slides) / len(slides)
        flags = sorted({f for s in result.steps for f in s.flags})
        row["flags"] = ";".join(flags) if flags else None
    if result.multipliers is not None:
        row["floquet_max"] = result.floquet_max
        row["multipliers"] = json.dumps(
            [[float(complex(m).real), float(complex(m).imag)] for m in result.multipliers])
    row["sr"] = result.sr
    return row


def edge_row(model: str, engine: str, base: Params, edge, friction: str = "no_slip") -> dict:
    """A located edge of a continuation (reference_solver.continuation.Edge)."""
    row = {"model": model, "engine": engine, "friction": friction, **base.as_dict(model)}
    row[edge.name] = None  # the axis varies along the chain
    row.update(axis=edge.name, value=None if edge.value is None else float(edge.value),
               kind=str(edge.kind),
               side=str(edge.side), detail=_one_line(getattr(edge, "detail", "")))
    return row


def bracket_edges(rows: list[dict], model: str, axis: str) -> list[dict]:
    """Existence edges bracketed by the grid (MuJoCo, which has no continuation): at
    the midpoint between neighbouring axis values where a curve starts or stops
    walking. ``side`` says where the gait exists, as continuation.Edge: "below" (for
    smaller values) or "above"."""
    names = param_names(model)
    curves: dict[tuple, list[dict]] = {}
    for r in rows:
        curves.setdefault(tuple(r[n] for n in names if n != axis), []).append(r)
    out = []
    for curve in curves.values():
        curve.sort(key=lambda r: r[axis])
        for lo, hi in zip(curve, curve[1:]):
            walks_lo, walks_hi = lo["status"] == "walking", hi["status"] == "walking"
            if walks_lo == walks_hi:
                continue
            bad = hi if walks_lo else lo
            row = {k: lo[k] for k in ("model", "engine", "friction", *names)}
            row[axis] = None
            row.update(axis=axis, value=0.5 * (lo[axis] + hi[axis]), kind="bracket",
                       side="below" if walks_lo else "above",
                       detail=f"bracketed by the grid: walks at {axis}="
                              f"{(lo if walks_lo else hi)[axis]:g}, "
                              f"{bad['failure_reason'] or bad['status']} at {bad[axis]:g}")
            out.append(row)
    return out


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def _parse(col: str, text: str, text_cols) -> object:
    if col in text_cols:
        return text if text != "" else None
    return None if text == "" else float(text)


class Table:
    """An append-only CSV table with a fixed header; rows flushed one by one."""

    def __init__(self, path: str, columns: list[str], text_cols=TEXT_COLUMNS):
        self.path, self.columns, self.text_cols = path, list(columns), text_cols
        self._f = None

    # -- reading ---------------------------------------------------------------
    def read(self) -> list[dict]:
        """The complete rows already in the file (a torn last line is cut off)."""
        if not os.path.exists(self.path):
            return []
        with open(self.path, "rb") as f:
            data = f.read()
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(cut)
            data = data[:cut]
        if not data:
            return []
        # a field may be as long as the file (a Markov pilot's landings, one field per
        # walk); csv's limit is process-wide and only ever raised here
        csv.field_size_limit(max(csv.field_size_limit(), len(data)))
        reader = csv.reader(io.StringIO(data.decode("utf-8")))
        header = next(reader)
        if header != self.columns:
            raise StoreError(
                f"{self.path} has other columns than this study writes (another model, "
                "or another version of vcrw): use another --out")
        rows = []
        for rec in reader:
            if len(rec) != len(header):
                raise StoreError(f"{self.path}: line {reader.line_num} is malformed")
            rows.append({c: _parse(c, t, self.text_cols) for c, t in zip(header, rec)})
        return rows

    # -- writing ---------------------------------------------------------------
    def open(self, fresh: bool = False) -> "Table":
        new = fresh or not os.path.exists(self.path) or os.path.getsize(self.path) == 0
        self._f = open(self.path, "w" if new else "a", encoding="utf-8", newline="")
        if new:
            self._write_line(self.columns)
        return self

    def _write_line(self, values) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        self._f.write(buf.getvalue())  # one write of a whole line, then flush
        self._f.flush()

    def append(self, row: dict) -> None:
        self._write_line([_fmt(row.get(c)) for c in self.columns])

    def rewrite(self, rows: list[dict]) -> None:
        """Replace the whole file by ``rows`` (atomically: temp file, then rename)."""
        final, self.path = self.path, self.path + ".tmp"
        try:
            self.open(fresh=True)
            for row in rows:
                self.append(row)
            self.close()
            os.replace(self.path, final)
        finally:
            self.path = final

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


def rows_table(path: str, model: str) -> Table:
    return Table(path, row_columns(model))


def edges_table(path: str, model: str) -> Table:
    return Table(path, edge_columns(model), text_cols=EDGE_TEXT)


def check_compatible(rows: list[dict], path: str, model: str, engine: str,
                     fixed: dict, friction: str = "no_slip") -> None:
    """Refuse a file whose rows come from another model, engine, friction law or fixed
    parameter."""
    for row in rows:
        if (row["model"], row["engine"]) != (model, engine):
            raise StoreError(
                f"{path} holds a study of {row['model']} with engine {row['engine']}, "
                f"not {model} with {engine}: use another --out")
        if row["friction"] != friction:
            raise StoreError(
                f"{path} holds a sweep with friction {row['friction']}, not {friction}: "
                "use another --out")
        for name, value in fixed.items():
            if row[name] != float(value):
                raise StoreError(
                    f"{path} was made with {name}={row[name]:g}, this study fixes "
                    f"{name}={value:g}: use another --out or the same parameters")


def unique_edges(rows: list[dict]) -> list[dict]:
    """Edge rows without repeats (a chain cut short before its rows were all written
    is run again on resume, and writes its edges again)."""
    seen, out = set(), []
    for row in rows:
        key = tuple(sorted((k, v) for k, v in row.items() if k != "detail"))
        if key not in seen:
            seen.add(key)
            out.append(row)
    return out


def _arrow_types(columns: list[str], text_cols) -> dict:
    import pyarrow as pa
    return {c: pa.string() if c in text_cols else pa.float64() for c in columns}


def write_parquet(table: Table, parquet_path: str) -> None:
    """Rebuild the Parquet file from the CSV (atomically: temp file, then rename)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    types = _arrow_types(table.columns, table.text_cols)
    if os.path.exists(table.path) and os.path.getsize(table.path) > 0:
        data = pacsv.read_csv(
            table.path, convert_options=pacsv.ConvertOptions(
                column_types=types, null_values=[""], strings_can_be_null=True,
                quoted_strings_can_be_null=True))
    else:
        data = pa.table({c: pa.array([], type=t) for c, t in types.items()})
    tmp = parquet_path + ".tmp"
    pq.write_table(data, tmp)
    os.replace(tmp, parquet_path)
