"""Package discovery for setuptools (the project's metadata is in pyproject.toml).

The code packages are found automatically; the data folders of the repository are shipped inside the packages that
read them (reducer.resources): models/designs as ``reducer.designs``, models/fe_tables as ``reducer.fe_tables``
(the FE pair law's tables), models/mjcf as ``mbsim.mjcf``, tests/golden as ``comparison.golden``. A mapped package
needs setup.py: pyproject.toml's package discovery cannot rename folders.
"""

from setuptools import find_packages, setup

CODE = ("reducer", "lumped", "mbsim", "fe", "comparison", "studies", "cli")
DATA = {"reducer.designs": "models/designs", "reducer.fe_tables": "models/fe_tables", "mbsim.mjcf": "models/mjcf",
        "comparison.golden": "tests/golden"}
DATA_FILES = {"reducer.designs": ["*.toml"], "reducer.fe_tables": ["*.npz", "*.json"],
              "mbsim.mjcf": ["*/*.xml", "*/*.json", "*/*.md", "*/assets/*.obj"], "comparison.golden": ["*/*.json"]}

setup(
    packages=find_packages(include=[p for c in CODE for p in (c, f"{c}.*")]) + list(DATA),
    package_dir=DATA,
    package_data=DATA_FILES,
    include_package_data=False,  # exactly DATA_FILES (the data folders are not packages of their own)
)
