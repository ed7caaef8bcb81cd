"""``python -m jointlab.analysis``: the predicted-against-measured table of docs/boundaries.md."""

from __future__ import annotations

import sys
import time

from jointlab.analysis.table import ROWS, compute, markdown


def main() -> int:
    results = []
    for row in ROWS:
        start = time.perf_counter()
        predicted, measured = compute(row)
        results.append((row, predicted, measured))
        print(f"{row.label} {row.feature}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
    print(markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
