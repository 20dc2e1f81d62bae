"""The exit codes of ``vcrw`` (docs/cli.md)."""
EXIT_OK = 0
EXIT_VALIDATION_FAILED = 1    # vcrw validate: a row is outside its tolerance
EXIT_BAD_INPUT = 2            # one line on stderr, nothing written
EXIT_NO_GAIT = 3              # the walker fell, stopped, slipped, ...
EXIT_INTERRUPTED = 130        # Ctrl-C
EXIT_BROKEN_PIPE = 141        # the reader of stdout went away (128 + SIGPIPE)
