"""Runtime stage: the fixed-rate loop, its plugins, the robot API and hot-plug."""

from .api import ChainInfo, RobotAPI
from .history import HistoryPlugin
from .loop import Backend, LoopStats, Reconfiguration, Runtime
from .plugins import ControllerPlugin, Plugin

__all__ = ["Backend", "ChainInfo", "ControllerPlugin", "HistoryPlugin", "LoopStats", "Plugin", "Reconfiguration", "RobotAPI", "Runtime"]
