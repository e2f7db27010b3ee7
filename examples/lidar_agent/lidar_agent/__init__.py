"""An example navsim-lite agent plugin that reads the LiDAR (docs/writing-an-agent.md walks through it)."""

from lidar_agent.agent import LidarBrakeAgent, LidarBrakeConfig

__all__ = ["LidarBrakeAgent", "LidarBrakeConfig"]
