"""What C and C++ libraries (ffmpeg inside OpenCV, urdfdom inside Pinocchio) write straight to the
process's stderr, caught so that it reaches the user folded into vservo's one line instead of as
lines of their own."""

import os
import re
import sys
import tempfile

_PREFIX = re.compile(r"^\[[^\]]* @ 0x[0-9a-f]+\] ")  # ffmpeg's "[mov,mp4,… @ 0x55…] "


class NativeStderr:
    """File descriptor 2 sent to a temporary file inside each ``with`` block; the lines written
    there gathered in ``lines``. One instance serves many blocks (a block a frame)."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self._file = tempfile.TemporaryFile()  # noqa: SIM115 -- held across blocks, closed by close()

    def __enter__(self) -> "NativeStderr":
        sys.stderr.flush()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc) -> None:
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        text = self._file.read().decode(errors="replace")
        self._file.seek(0)
        self._file.truncate()
        self.lines += [_PREFIX.sub("", line).strip() for line in text.splitlines() if line.strip()]

    def close(self) -> None:
        self._file.close()
