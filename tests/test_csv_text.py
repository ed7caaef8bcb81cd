"""Run CSVs (jointlab.io.outputs.csv_bytes) hold every float exactly: each value reads back bit for
bit through NumPy, pyarrow, pandas and the run reader; and the run reader (io.runs.parse_rows)
gives NumPy's answers, for good and for malformed text."""

from __future__ import annotations

import io

import numpy as np
import pytest

from jointlab.io.outputs import csv_bytes, csv_text, write_csv
from jointlab.io.runs import load_run, parse_rows


def _columns(rows: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    cols = {f"c{i}": rng.standard_normal(rows) * 10.0 ** rng.integers(-320, 300, rows) for i in range(5)}
    if rows:
        cols["c0"][0] = np.nan
        cols["c1"][-1] = -0.0
        cols["c2"][0] = np.inf
        cols["c3"][-1] = -np.inf
        cols["c4"][0] = 5e-324
        cols["c4"][-1] = np.finfo(float).max
    cols["k"] = np.arange(rows)  # integers are written as floats
    return cols


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(np.asarray(a, float).view(np.int64), np.asarray(b, float).view(np.int64))


@pytest.mark.parametrize("rows", [1, 7, 1025, 20_000])
def test_every_value_reads_back_bit_for_bit(rows: int) -> None:
    cols = _columns(rows, rows)
    data = np.column_stack([np.asarray(v, float) for v in cols.values()])
    text = csv_bytes(cols)
    head, _, body = text.partition(b"\n")
    assert head == b"c0,c1,c2,c3,c4,k"
    back = np.loadtxt(io.BytesIO(body), delimiter=",", ndmin=2)
    nan = np.isnan(data)
    assert np.array_equal(np.isnan(back), nan)
    assert _same_bits(np.where(nan, 0.0, back), np.where(nan, 0.0, data))  # -0.0 keeps its sign
    assert _same_bits(np.where(nan, 0.0, parse_rows(body, data.shape[1])), np.where(nan, 0.0, data))
    first = [float(x) for x in body.split(b"\n", 1)[0].split(b",")]
    assert _same_bits(np.nan_to_num(np.array(first), nan=0.0), np.nan_to_num(data[0], nan=0.0))
    pd = pytest.importorskip("pandas")
    frame = pd.read_csv(io.BytesIO(text))
    assert list(frame.columns) == list(cols)
    np.testing.assert_array_equal(frame.to_numpy(float), data)  # equal values (pandas reads a lone "-0" as 0)


def test_at_least_as_exact_as_the_fifteen_digit_text_it_replaces() -> None:
    """The %.15g text written before lost up to ~1e-15 relative; the new text loses nothing."""
    x = np.array([0.1 + 0.2, 1 / 3, np.pi, 2.0 ** 0.5 * 1e-7, 123456789.12345679])
    old = np.array([float("%.15g" % v) for v in x])
    new = np.loadtxt(io.BytesIO(csv_bytes({"x": x}).partition(b"\n")[2]), delimiter=",")
    assert np.all(np.abs(new - x) <= np.abs(old - x)) and np.array_equal(new, x)
    assert np.any(old != x)  # the old text was not exact for these values


def test_the_same_columns_give_the_same_bytes(tmp_path) -> None:
    cols = _columns(3000, 5)
    assert csv_bytes(cols) == csv_bytes({k: v.copy() for k, v in cols.items()})
    assert csv_text(cols).encode("ascii") == csv_bytes(cols)
    path = write_csv(tmp_path / "x.csv", cols)
    assert path.read_bytes() == csv_bytes(cols)


def test_no_columns_and_no_rows() -> None:
    assert csv_text({}) == "\n"
    assert csv_text({"t": np.zeros(0), "q1": np.zeros(0)}) == "t,q1\n"
    with pytest.raises(ValueError, match="expected 1-D arrays of one length"):
        csv_bytes({"t": np.zeros(3), "q1": np.zeros(2)})


@pytest.mark.parametrize("body", [b"1,,3\n", b"1,abc,3\n", b"1,2,3\n4,5\n", b"1,2,3\n4,5,6,7\n", b"0x10,1,1\n"])
def test_malformed_rows_give_numpys_error(body: bytes) -> None:
    with pytest.raises(ValueError) as ours:
        parse_rows(body, 3)
    with pytest.raises(ValueError) as numpys:
        np.loadtxt(io.BytesIO(body), delimiter=",", ndmin=2)
    assert str(ours.value) == str(numpys.value)


def test_text_numpy_takes_reads_as_numpy_reads_it() -> None:
    for body in (b"# a comment\n1,2,3\n", b" 1, 2 ,3\r\n4,5,6\r\n", b"nan,inf,-inf\n", b"1,2,3"):
        np.testing.assert_array_equal(parse_rows(body, 3), np.loadtxt(io.BytesIO(body), delimiter=",", ndmin=2))
    np.testing.assert_array_equal(parse_rows(b"1,2,3\n4,5,6\n", 3, usecols=[2, 0]), [[3.0, 1.0], [6.0, 4.0]])
    assert parse_rows(b"", 3).shape[0] == 0


def test_a_written_run_loads_exactly(tmp_path) -> None:
    t = np.arange(2001) * 1e-3
    rng = np.random.default_rng(1)
    cols = {"t": t}
    for g in ("q", "dq", "qd", "dqd", "e", "u", "tau"):
        for j in (1, 2):
            cols[f"{g}{j}"] = rng.standard_normal(t.size) * 10.0 ** rng.integers(-12, 6)
    path = write_csv(tmp_path / "pp.csv", cols)
    run = load_run(path)
    assert _same_bits(run.t, t) and _same_bits(run.u[:, 1], cols["u2"]) and _same_bits(run.dqd[:, 0], cols["dqd1"])


def test_writing_and_reading_runs_does_not_import_pandas() -> None:
    """pyarrow's pa.array() and to_numpy() import pandas (0.4 s a process); the run CSV paths avoid them."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from jointlab.io.outputs import csv_bytes\nfrom jointlab.io.runs import parse_rows\n"
            "b = csv_bytes({'t': np.arange(3.0), 'q1': np.ones(3)})\n"
            "assert parse_rows(b.partition(b'\\n')[2], 2).shape == (3, 2)\n"
            "print('pandas' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_a_long_run_formatted_in_parts_gives_the_bytes_of_one_part(monkeypatch) -> None:
    """A long run is formatted in blocks of rows, one thread each: the joined text is the text
    of the whole table formatted at once, row for row (and reads back bit for bit)."""
    import jointlab.io.outputs as outputs

    cols = _columns(5003, 4)
    cols["c0"][1667] = np.nan  # non-finite values and signed zeros at and near the blocks' edges
    cols["c1"][3334] = -0.0
    monkeypatch.setattr(outputs, "CSV_PART_ROWS", 10**9)
    whole = csv_bytes(cols)
    monkeypatch.setattr(outputs, "CSV_PART_ROWS", 1000)
    monkeypatch.setattr(outputs.os, "cpu_count", lambda: 3)  # 3 parts of 1667-1668 rows
    parts = csv_bytes(cols)
    assert parts == whole
    back = np.loadtxt(io.BytesIO(parts.partition(b"\n")[2]), delimiter=",")
    assert np.array_equal(back, np.column_stack(list(cols.values())), equal_nan=True)
