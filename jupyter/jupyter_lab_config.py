# JupyterLab configuration of the course, read by README's launch command:
#
#     jupyter lab --allow-root --config=jupyter/jupyter_lab_config.py
#
# - the server's root is the repository, so that links from the chapters such as ../ERRATA.md#e3
#   resolve (with `jupyter lab notebooks/` they would point outside the server and 404);
# - the course opens on chapter 0;
# - JupyterLab reads the settings in jupyter/lab-settings/overrides.json (defaults a student can
#   still change in Settings): no news pop-up and no update check; widget comms NOT on kernel
#   subshells (with ipykernel >= 7 ipympl would draw on a second thread while a cell draws on the
#   main one; matplotlib is not thread-safe: blank canvases, mathtext ParseExceptions -- see
#   environment.md); Markdown files such as ERRATA.md open rendered.
from pathlib import Path

HERE = Path(__file__).resolve().parent
c = get_config()  # noqa: F821 - provided by traitlets when it loads this file

c.ServerApp.root_dir = str(HERE.parent)
c.LabApp.default_url = "/lab/tree/notebooks/00-model.ipynb"
c.LabApp.app_settings_dir = str(HERE / "lab-settings")
c.LabApp.news_url = None
c.LabApp.check_for_updates_class = "jupyterlab.NeverCheckForUpdate"
