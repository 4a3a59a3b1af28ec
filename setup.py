"""catkin_python_setup entry: installs the dualgrasp library from src/."""
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(packages=["dualgrasp"], package_dir={"": "src"}))
