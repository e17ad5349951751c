"""Packaging beyond pyproject.toml: the repository's top-level ``modelica/`` (the models cosim
compiles into FMUs) travels inside the package as ``cosim/modelica``, so that an installed
cosim (``pip install .`` or a wheel) can build its FMUs; `cosim.toolchain.builder.modelica_dir`
finds it there, or in the source checkout."""

from setuptools import find_packages, setup

setup(packages=find_packages(include=["cosim*"]) + ["cosim.modelica"],
      package_dir={"cosim.modelica": "modelica"})
