"""What pyproject.toml cannot say: the dashboard goes into the wheel.

The top-level ``frontend/`` folder is installed as the package data of ``backend.frontend`` (next to the
code that serves it, found by ``backend.main.frontend_dir``), so that ``pip install .`` and a built wheel
serve the dashboard from any folder.  ``[tool.setuptools.packages.find]`` cannot add a package whose
folder lies elsewhere, so the package list is made here; all other metadata is in pyproject.toml.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["backend", "backend.*", "calib_store", "calib_store.*"]), "backend.frontend"],
    package_dir={"backend.frontend": "frontend"},
    # the schema revisions ship as the packages calib_store.migrations and calib_store.migrations.versions
    package_data={
        "backend": ["sim/data/*.csv", "sim/data/*.txt"],
        "backend.frontend": ["**/*"],
    },
    include_package_data=False,
)
