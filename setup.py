"""Package list for setuptools, found from the folders (pyproject.toml holds everything else).

``methods/``, ``systems/`` (with ``systems/profiles/``) and ``metrics/`` live at the top of the
repository and install as ``iocbench.methods`` / ``iocbench.systems`` / ``iocbench.metrics``: their
subpackages (a plugin may be a package) are found here, so adding a plugin package never edits a list.
``results/reference/`` installs as the package data ``iocbench/reference/`` (the committed reference
results, read by ``iocbench report --reference``).
"""

from setuptools import find_packages, setup

MAPPED = {"iocbench.methods": "methods", "iocbench.systems": "systems", "iocbench.metrics": "metrics"}
#: the committed reference results ship as package data (their files: pyproject's package-data), so
#: `iocbench report --reference` works installed
REFERENCE = {"iocbench.reference": "results/reference"}

packages = [p for p in find_packages(include=["iocbench", "iocbench.*"])]
for name, folder in MAPPED.items():
    packages += [name] + [f"{name}.{sub}" for sub in find_packages(folder)]

setup(
    packages=sorted(set(packages) | set(REFERENCE)),
    package_dir={"iocbench": "iocbench", **MAPPED, **REFERENCE},
)
