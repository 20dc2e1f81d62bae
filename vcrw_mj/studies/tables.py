"""Small tables written whole: the family comparison's and the drop test's CSV files."""
from __future__ import annotations

import csv
import os


def write_csv(path: str, rows: list[dict], columns) -> None:
    """All rows at once through a temporary file: a table is whole or absent."""
    tmp = f"{path}.part"
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k, "")) for k in columns})
    os.replace(tmp, path)
