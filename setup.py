"""Package discovery (the metadata is pyproject.toml's): every package under benchmark/ and baselines/,
found rather than listed, plus the repository's splits/ shipped as benchmark.splits."""
from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["benchmark", "benchmark.*", "baselines", "baselines.*"]), "benchmark.splits"],
      package_dir={"benchmark.splits": "splits"})
