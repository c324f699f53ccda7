"""What every source yields: `Frame`s, the 0-based position in the source as read, the time in integer
nanoseconds (the message's header stamp in a recording, exactly; frame / fps otherwise), the image as
8-bit grey, or None with the reason when it cannot be decoded — the run goes on and the frame's dots
are lost — and the camera's frame_id when the message names one."""

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from vservo_cli.core.errors import VservoError
from vservo_cli.core.stamps import Stamped

DEFAULT_FPS = 25.0


@dataclass(frozen=True)
class Frame(Stamped):
    """One image of a source; ``image`` is None when it could not be decoded (``error`` says why)."""

    index: int
    stamp_ns: int
    image: np.ndarray | None
    name: str
    error: str | None = None
    frame_id: str = ""  # the message header's, in a recording


@dataclass
class Source:
    """An opened source: its kind, the frames it will give, and how many when that is known.
    Iterating it gives the frames, once: they are read as they come, from a file or a stream."""

    kind: str
    frames: Iterator[Frame]
    count: int | None
    description: str
    _read: bool = field(default=False, init=False, repr=False)

    def __iter__(self) -> Iterator[Frame]:
        if self._read:
            raise VservoError(f"{self.description}: its frames were read already; open the source again")
        self._read = True
        return self.frames


def selected(src: Source, first: int, last: int | None) -> Source:
    """Frames first..last (inclusive, 0-based positions in the source as read)."""
    if first < 0 or (last is not None and last < first):
        raise VservoError(f"--first {first} --last {last}: not a range of frames")

    def frames() -> Iterator[Frame]:
        for f in src.frames:
            if last is not None and f.index > last:
                return
            if f.index >= first:
                yield f

    count = None
    if src.count is not None:
        end = src.count - 1 if last is None else min(last, src.count - 1)
        count = max(end - first + 1, 0)
    return Source(src.kind, frames(), count, src.description)
