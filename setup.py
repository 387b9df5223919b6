# Stub for colcon (ament_python build type), which needs a setup.py.
# All metadata lives in pyproject.toml; see docs/ROS.md.
from setuptools import setup

setup()
