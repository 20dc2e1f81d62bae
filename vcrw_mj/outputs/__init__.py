"""What runs leave behind: MCAP logs with Foxglove views, videos, progress bars, and
the output-path checks that run before any work."""
