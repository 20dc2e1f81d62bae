"""``vcrw render FILE.mcap -o FILE.mp4``: a video from a log of either engine.

A log cut short by an interrupted run renders up to where it ends, with a one-line
warning; a file that is not a readable log is bad input (exit 2, one line).
"""
from __future__ import annotations

import sys
import warnings


def main(args) -> int:
    from .cli import EXIT_OK, InputError
    from .mcap_log import LogError, PartialLogWarning, read_log
    from .outputs import check_writable
    from .video import VideoError, render_run

    check_writable(args.output)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PartialLogWarning)
            run = read_log(args.log)
        for w in caught:
            if issubclass(w.category, PartialLogWarning):
                print(f"vcrw: warning: {w.message}", file=sys.stderr)
        stats = render_run(run, args.output)
    except (LogError, VideoError) as e:
        raise InputError(str(e)) from None
    print(f"wrote {args.output}: {stats.frames} frames, {stats.width}x{stats.height} at "
          f"{stats.fps:g} fps ({run.duration:.3g} s of walking); rendered at "
          f"{stats.render_fps:.0f} frames/s, {stats.total_s:.2f} s in all")
    return EXIT_OK
