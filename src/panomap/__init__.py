"""panomap: city-scale continual neural semantic mapping from LiDAR."""

__version__ = "0.1.0"
