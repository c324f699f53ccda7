"""The one error type that reaches the user."""

USAGE = 2  # bad usage or bad input: missing file, wrong format, unknown key
FAILED = 1  # the work ran but failed: tracking lost, pose impossible, loop diverged


class VservoError(Exception):
    """An error for the user: one line naming the file, frame or key, and the exit code."""

    def __init__(self, message: str, exit_code: int = USAGE):
        super().__init__(message)
        self.exit_code = exit_code
