"""Package discovery (the metadata is pyproject.toml's): every package under benchmark/ and baselines/,
found rather than listed; the folders that hold data and no code (the Hydra config tree, the shipped
weights) as namespace packages, so their files ship as package data; the repository's splits/ as
benchmark.splits."""
from setuptools import find_namespace_packages, find_packages, setup

setup(packages=[*find_packages(include=["benchmark", "benchmark.*", "baselines", "baselines.*"]),
                *find_namespace_packages(include=["benchmark.conf.*", "baselines.weights"]), "benchmark.splits"],
      package_dir={"benchmark.splits": "splits"})
