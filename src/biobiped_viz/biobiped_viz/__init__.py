"""Seeing the robot: pictures, videos, the Foxglove scene and the live view."""
