"""``jointlab video FOLDER [--controllers a,b] [--fps N] [--size WxH] [--gif] [--jobs N]``: render an
experiment's videos from its CSV files."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from jointlab.cli.flags import check_no_links, controllers_list, hold_lock, precheck_folder, size, whole_number


def register(sub) -> None:
    p = sub.add_parser("video", help="render an experiment's videos from its CSV files")
    p.add_argument("folder", type=Path)
    p.add_argument("--controllers", type=controllers_list, default=None)
    p.add_argument("--fps", type=whole_number(1, 240), default=30)
    p.add_argument("--size", type=size, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--gif", action="store_true", help="write GIF clips instead of MP4")
    p.add_argument("--jobs", type=whole_number(1, 64), default=os.cpu_count() or 1)
    p.set_defaults(handler=cmd_video)


def cmd_video(args: argparse.Namespace) -> int:
    precheck_folder(args.folder)  # before MuJoCo and the encoder load
    from jointlab.viz.video import render_directory

    hold_lock(args, args.folder, flag="FOLDER")
    check_no_links(args.folder / "videos", flag="FOLDER")
    paths = render_directory(
        args.folder, controllers=args.controllers, fps=args.fps, size=args.size, gif=args.gif, jobs=args.jobs
    )
    for path in paths:
        print(path)
    return 0
