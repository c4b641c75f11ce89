"""A campaign's summary table as pandas reads it (``Campaign.to_pandas``, ``summary.parquet``)."""

from __future__ import annotations


def number_or_text(text: str):
    """A parameter's value as the table shows it: a number where it is one, else its text."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return text
    return int(value) if value.is_integer() and "." not in str(text) and "e" not in str(text).lower() else value


def parquet_available() -> bool:
    """Whether pandas and pyarrow are installed (the ``analysis`` extra)."""
    import importlib.util

    return all(importlib.util.find_spec(name) is not None for name in ("pandas", "pyarrow"))


def summary_frame(rows: list[dict], columns: list[str], typed: tuple[str, ...]):
    """A DataFrame of the summary ``rows`` indexed by run; each of the ``typed`` columns (the
    parameters and metrics) of one type: numbers with NaN for "" (a missing value in the CSV),
    booleans, or text with None."""
    import pandas as pd

    frame = pd.DataFrame(rows, columns=columns).set_index("run")
    for column in typed:
        values = [None if v == "" else v for v in frame[column]]
        present = [v for v in values if v is not None]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            frame[column] = pd.to_numeric(pd.Series(values, index=frame.index, dtype=object))
        elif all(isinstance(v, bool) for v in present):
            frame[column] = pd.Series(values, index=frame.index, dtype="boolean")
        else:  # text, or text beside numbers: one type for the column
            frame[column] = pd.Series([None if v is None else str(v) for v in values], index=frame.index,
                                      dtype=object)
    return frame
