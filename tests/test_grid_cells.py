"""A grid's cells rendered into viewports of one framebuffer look like cells rendered one by one."""

from __future__ import annotations

import numpy as np
import pytest

from jointlab.arm.params import ArmParams
from jointlab.errors import RenderError


def test_render_cells_matches_cells_rendered_alone() -> None:
    from jointlab.viz.frames import ArmFrames
    from jointlab.viz.video import check_renderer

    try:
        check_renderer()
    except RenderError as exc:
        pytest.skip(f"no off-screen GL here: {exc}")
    arm, cell = ArmParams(), (160, 120)
    cells = [(np.array([0.3 * k, -0.2 * k]), np.array([0.3 * k + 0.1, -0.2 * k]), None, (f"run {k}", "t = 0.000 s"))
             for k in range(3)]
    with ArmFrames(arm, cell) as frames:
        alone = [frames.render(q, qd, trail=trail, caption=lines) for q, qd, trail, lines in cells]
    with ArmFrames(arm, cell, canvas=(2 * cell[0], 2 * cell[1])) as frames:
        grid = frames.render_cells(cells, 2, 40)
        with pytest.raises(RenderError, match="render_cells"):
            frames.render(*cells[0][:2])
    assert grid.shape == (2 * cell[1], 2 * cell[0], 3)
    for i, image in enumerate(alone):
        r, c = divmod(i, 2)
        part = grid[r * cell[1]:(r + 1) * cell[1], c * cell[0]:(c + 1) * cell[0]].astype(int)
        diff = np.abs(part - image.astype(int))
        assert diff.max() <= 8 and (diff > 0).mean() < 0.02, (i, diff.max(), (diff > 0).mean())  # multisampling edges
    assert (grid[cell[1]:, cell[0]:] == 40).all()  # the uncovered cell is the background
