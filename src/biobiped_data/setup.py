"""ament_python package biobiped_data: its metadata, data files and entry points are in setup.cfg."""

from setuptools import setup

setup()
