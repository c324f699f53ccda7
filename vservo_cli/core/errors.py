"""The one error type that reaches the user."""

USAGE = 2  # bad usage or bad input: missing file, wrong format, unknown key
FAILED = 1  # the work ran but failed: tracking lost, pose impossible, loop diverged
INTERRUPTED = 130  # Ctrl-C: what was finished is kept, whole (the shell's 128 + SIGINT)


class VservoError(Exception):
    """An error for the user: one line naming the file, frame or key, and the exit code."""

    def __init__(self, message: str, exit_code: int = USAGE):
        super().__init__(message)
        self.exit_code = exit_code


class InterruptError(VservoError):
    """Ctrl-C, with what was kept and how to resume: printed as one line, exit 130."""

    def __init__(self, message: str):
        super().__init__(message, INTERRUPTED)


class VservoWarning(UserWarning):
    """A warning of vservo's own (a frame skipped, a file read as far as it goes): shown on stderr.
    Other libraries' warnings are silenced unless --debug."""
