"""Sphinx configuration of iocbench's documentation site (``nox -s docs``; warnings are errors there).

Pages are Markdown (MyST); the API reference comes from the docstrings (autodoc with napoleon, numpy style);
the gallery (``examples/``) is executed on every build by sphinx-gallery; the study-file reference, the
results columns and the performance page are generated from the code and the committed records by the
local extension ``_ext/iocbench_docs.py`` before the pages are read.
"""

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
# the examples and autodoc run with one BLAS thread (as the benchmarks do) and write no cache into $HOME
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

from iocbench import __version__  # noqa: E402

project = "iocbench"
author = "iocbench developers"
copyright = "iocbench developers, MIT License"
release = version = __version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx_gallery.gen_gallery",
    "iocbench_docs",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
# generated/ pages are included by studies.md, results.md and performance.md, not read on their own
exclude_patterns = ["_build", "_ext", "generated", "examples", "auto_examples/*.ipynb", "auto_examples/*.py"]
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]
suppress_warnings = ["myst.header"]  # the generated methods page starts at level 2 under its own title

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
napoleon_google_docstring = False
napoleon_numpy_docstring = True

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "abort_on_example_error": True,
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "plot_gallery": "True",
}

html_theme = "furo"
html_title = f"iocbench {release}"
html_static_path = ["_static"]
html_show_sourcelink = False
