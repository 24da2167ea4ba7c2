"""Packages of the wheel: ``jaxpick*`` and the clone's top-level ``configs/`` folder, mapped
onto ``jaxpick/configs`` so that ``load_config("default.json")`` works from an installed
wheel (``jaxpick.train._config.CONFIG_DIR`` looks there first, then at ``../configs``).
Everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(packages=find_packages(include=["jaxpick", "jaxpick.*"]) + ["jaxpick.configs"],
      package_dir={"jaxpick.configs": "configs"},
      package_data={"jaxpick.configs": ["*.json"]})
