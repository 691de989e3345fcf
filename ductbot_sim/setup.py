from setuptools import setup

setup()  # metadata, data files and entry points: setup.cfg
