"""Recordings: a run as an MCAP file that ROS 2 tools read as a bag, and reading it back."""

from .plugin import RecordPlugin, recording
from .recorder import Recorder, RecordError, RecordingSummary, dumps_event

__all__ = ["RecordError", "RecordPlugin", "Recorder", "RecordingSummary", "dumps_event", "recording"]
