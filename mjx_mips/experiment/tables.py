"""A study's rows as one table: the DataFrame `load_runs` returns, as Parquet (and as CSV.gz on demand).

    results/cpu_runs.parquet    typed (pandas, R's arrow, DuckDB, Polars); load_runs reads it back identical
    cpu_runs.csv.gz             the same rows as text (a spreadsheet, R's read.csv, pandas.read_csv):
                                `python sweeps/pack.py <root> --csv`, a copy results/ does not commit

One row per run and iteration, the settings as columns (`results.load_runs`'s docstring). Every
column keeps its dtype: numbers and text as themselves; a column of mixed values (a setting some
runs lack, NaN there, such as `keep_checkpoints` of runs older than it, or one that is null
everywhere, such as `chunk`) is written one JSON value per cell (`true`, `NaN`, `null`), except a
column of text and NaN, which is text with empty cells. The Parquet file's metadata holds how
each column was written and how the table was made (command, date, card: `write_tables`'
`about`), so `read_table` gives back the DataFrame written, value for value and dtype for dtype;
the CSV's floats are Python's shortest exact spelling, so it reads back to the same numbers.

A table is read only as the one its <root>.meta.json records (ABOUT, written beside it by
sweeps/pack.py with each file's size and sha256): an edited value, a column dropped or added, a
row duplicated, a table without its record beside it are refused in one line (Damaged), never
read as runs.
"""
from __future__ import annotations

import gzip
import hashlib
import io
import json
import math
import pathlib

from mjx_mips.experiment.errors import Damaged
from mjx_mips.experiment.files import read_regular

METADATA_KEY = b"mjx_mips"  # the Parquet schema metadata holding `about` and the columns' kinds
TABLE_FORMATS = (".parquet", ".csv.gz")
ABOUT = ".meta.json"  # <root>.meta.json: how a root's table and archive were made, each file's sha256


def _missing(v) -> bool:
    return isinstance(v, float) and math.isnan(v)


def column_kind(col) -> str:
    """How a column is written: its dtype's name ("float64", "int64", "bool", "str", ...), or
    for a column of Python objects "object-str" (text and NaN) or "object-json" (anything else:
    one JSON value per cell)."""
    if col.dtype != object:
        return str(col.dtype)
    return "object-str" if all(isinstance(v, str) or _missing(v) for v in col) else "object-json"


def encoded(df) -> tuple["pandas.DataFrame", dict[str, str]]:
    """df with each object column as text (`column_kind`), and {column: kind}."""
    import pandas as pd

    kinds = {c: column_kind(df[c]) for c in df.columns}
    out = {}
    for c, kind in kinds.items():
        if kind == "object-str":
            out[c] = pd.Series([None if _missing(v) else v for v in df[c]], dtype=object)
        elif kind == "object-json":
            out[c] = pd.Series([json.dumps(v, allow_nan=True) for v in df[c]], dtype=object)
        else:
            out[c] = df[c]
    return pd.DataFrame(out, index=df.index), kinds


def decoded(df, kinds: dict[str, str]) -> "pandas.DataFrame":
    """The DataFrame `encoded` was given, from what it wrote (read back) and its kinds."""
    import pandas as pd

    out = {}
    for c in df.columns:
        kind = kinds.get(c)
        if kind == "object-str":
            out[c] = pd.Series([v if isinstance(v, str) else math.nan for v in df[c]], dtype=object)
        elif kind == "object-json":
            out[c] = pd.Series([json.loads(v) for v in df[c]], dtype=object)
        elif kind is not None and str(df[c].dtype) != kind:
            out[c] = df[c].astype(kind)
        else:
            out[c] = df[c]
    return pd.DataFrame(out, index=pd.RangeIndex(len(df)))


def parquet_bytes(df, about: dict) -> bytes:
    """The Parquet file of df (zstd), `about` and the columns' kinds in its metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table_df, kinds = encoded(df)
    table = pa.Table.from_pandas(table_df, preserve_index=False)
    meta = dict(table.schema.metadata or {}) | {METADATA_KEY: json.dumps(about | {"columns": kinds}).encode()}
    buf = io.BytesIO()
    pq.write_table(table.replace_schema_metadata(meta), buf, compression="zstd", compression_level=19)
    return buf.getvalue()


def csv_gz_bytes(df) -> bytes:
    """The CSV of df (a header row, then one line per row; floats spelled exactly, a missing value
    an empty cell, mixed columns one JSON value per cell), gzipped with no time stamp (the same
    rows give the same bytes)."""
    table_df, _ = encoded(df)
    return gzip.compress(table_df.to_csv(index=False, lineterminator="\n").encode(), compresslevel=9, mtime=0)


def read_about(path) -> dict:
    """A Parquet table's `about` (command, date, card, columns' kinds ...). Raises ValueError,
    OSError."""
    return read_about_bytes(read_regular(pathlib.Path(path)))


def read_about_bytes(data: bytes) -> dict:
    import pyarrow.parquet as pq

    meta = pq.read_schema(io.BytesIO(data)).metadata or {}
    if METADATA_KEY not in meta:
        raise ValueError("it holds no mjx_mips metadata (not a table sweeps/pack.py wrote)")
    about = json.loads(meta[METADATA_KEY])
    if not isinstance(about, dict) or not isinstance(about.get("columns", {}), dict):
        raise ValueError("its mjx_mips metadata is not the mapping sweeps/pack.py writes")
    return about


def record_of(table: pathlib.Path) -> pathlib.Path:
    """The <root>.meta.json that records <root>.parquet (or <root>.csv.gz)."""
    name = table.name
    stem = next((name[: -len(f)] for f in TABLE_FORMATS if name.endswith(f)), name)
    return table.with_name(stem + ABOUT)


def check_recorded(path: pathlib.Path, data: bytes) -> None:
    """data, read from path, is the file its <root>.meta.json records (its size and sha256).
    Raises Damaged (one line) where the record is missing, does not parse or does not name it, or
    the bytes differ: an edited table is never read as runs."""
    record = record_of(path)
    try:
        about = json.loads(read_regular(record, 2**24))
        said = about["files"][path.name]
        size, digest = said["bytes"], said["sha256"]
    except FileNotFoundError:
        raise Damaged(f"{path} cannot be checked: {record.name}, which records its sha256, is not beside it "
                      "(copy the two together, or pack the root again)") from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise Damaged(f"{path} cannot be checked: {record} does not record it ({type(e).__name__}: "
                      f"{str(e).splitlines()[0] if str(e) else ''}); pack the root again") from None
    if len(data) != size or hashlib.sha256(data).hexdigest() != digest:
        raise Damaged(f"{path} is not the table {record.name} records (its sha256 differs: edited or replaced?); "
                      "restore it, or pack the root again")


def read_table(path) -> "pandas.DataFrame":
    """A Parquet table `parquet_bytes` wrote, as the DataFrame it was written from, checked
    against its record (`check_recorded`). Raises Damaged, ValueError (or pyarrow's ArrowInvalid,
    an OSError) where it is no such table."""
    path = pathlib.Path(path)
    data = read_regular(path)
    check_recorded(path, data)
    return table_from_bytes(data)


def table_from_bytes(data: bytes) -> "pandas.DataFrame":
    """read_table of a Parquet file's bytes (unchecked: the caller holds the bytes it wrote)."""
    import pyarrow.parquet as pq

    about = read_about_bytes(data)
    return decoded(pq.read_table(io.BytesIO(data)).to_pandas(), about.get("columns", {}))


def is_table(path) -> bool:
    """A path named as a table of runs is (.parquet)."""
    return str(path).endswith(".parquet")


def is_csv_table(path) -> bool:
    """A path named as a table's CSV copy is (.csv.gz)."""
    return str(path).endswith(".csv.gz")
