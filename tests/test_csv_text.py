"""jointlab.io.outputs.csv_text writes what np.savetxt(fmt="%.15g") writes, byte for byte."""

from __future__ import annotations

import io

import numpy as np
import pytest

from jointlab.io.outputs import _CSV_CHUNK_ROWS, csv_text


def _savetxt(columns) -> str:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names]) if names else np.empty((0, 0))
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    np.savetxt(buf, data, fmt="%.15g", delimiter=",")
    return buf.getvalue()


@pytest.mark.parametrize("rows", [0, 1, 7, _CSV_CHUNK_ROWS - 1, _CSV_CHUNK_ROWS, _CSV_CHUNK_ROWS + 1, 3 * _CSV_CHUNK_ROWS + 5])
def test_csv_text_is_savetxt_byte_for_byte(rows: int) -> None:
    rng = np.random.default_rng(rows)
    cols = {f"c{i}": rng.standard_normal(rows) * 10.0 ** rng.integers(-320, 300, rows) for i in range(5)}
    if rows:
        cols["c0"][0] = np.nan
        cols["c1"][-1] = -0.0
        cols["c2"][0] = np.inf
        cols["c3"][-1] = -np.inf
        cols["c4"][0] = 5e-324
    cols["k"] = np.arange(rows)  # integers are written as floats, as savetxt does
    assert csv_text(cols) == _savetxt(cols)


def test_csv_text_of_no_columns() -> None:
    assert csv_text({}) == _savetxt({}) == "\n"
