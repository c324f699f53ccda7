"""Time stamps as recordings give them: integer nanoseconds, exact (a float of epoch seconds keeps
only about 0.2 µs), with the time in seconds derived from them."""


class Stamped:
    """A record of a moment (a frame, a table row) that holds ``stamp_ns``; its ``t`` in seconds."""

    stamp_ns: int

    @property
    def t(self) -> float:
        """The stamp in seconds."""
        return self.stamp_ns / 1e9
