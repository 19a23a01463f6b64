"""A private copy of the package and its plugin folders, for tests that add or edit project files.

``copy_project(root)`` copies ``iocbench/``, ``methods/``, ``systems/`` and ``metrics/`` under ``root`` (the plugin
folders linked into the copy's package as in a worktree), importable as ``iocbench`` with
``PYTHONPATH=<root>``. A file added to the checkout itself would show, while it exists, in every other
test running meanwhile (another xdist worker lists the methods, scans or hashes their files).
"""

import shutil
from pathlib import Path

import iocbench

ROOT = Path(iocbench.__file__).resolve().parent.parent
#: the plugin folders at the top of the repository (installed as iocbench.<folder>)
FOLDERS = ("methods", "systems", "metrics")


def copy_project(root: Path) -> Path:
    """Copy the package and the plugin folders into ``root`` (created); returns ``root``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")

    def ignore_links(folder, names):  # a worktree's iocbench/methods -> ../methods: linked again below
        top = Path(folder) == ROOT / "iocbench"
        return set(ignore(folder, names)) | {n for n in FOLDERS if top and Path(folder, n).is_symlink()}

    shutil.copytree(ROOT / "iocbench", root / "iocbench", ignore=ignore_links)
    for folder in FOLDERS:
        shutil.copytree(ROOT / folder, root / folder, ignore=ignore)
        (root / "iocbench" / folder).symlink_to(root / folder, target_is_directory=True)
    return root
