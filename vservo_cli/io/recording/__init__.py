"""Recordings and image sources, read and written.

Reading: every source (a folder, a printf pattern, a glob, a video, one image, a ROS 1 bag, a ROS 2
bag, an MCAP file) yields `Frame`s through `open_source`; a recording is a `Recording` over the reader
of its storage (`bag`, `mcap`). Writing: `writer` makes MCAP files and ROS 1 / ROS 2 bags.
"""

from vservo_cli.io.recording.frames import Frame, Source
from vservo_cli.io.recording.messages import decode_image_message
from vservo_cli.io.recording.reader import (
    CAMERA_INFO,
    Recording,
    camera_info,
    open_recording,
    read_joint_states,
)
from vservo_cli.io.recording.sources import open_source
from vservo_cli.io.recording.writer import (
    RecordingWriter,
    TfFrames,
    mcap_output,
    recorded_frame,
    write_joints_mcap,
    write_mcap,
)

__all__ = [
    "CAMERA_INFO", "Frame", "Recording", "RecordingWriter", "Source", "TfFrames",
    "camera_info", "decode_image_message", "mcap_output", "open_recording", "open_source", "read_joint_states",
    "recorded_frame", "write_joints_mcap", "write_mcap",
]  # fmt: skip
