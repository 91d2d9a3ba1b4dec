# JupyterLab's settings for the labs: `make lab` starts it with them, and so does the browser
# test of the labs (tests/browser/test_labs_jupyterlab.py). Nothing is fetched from the
# internet: no news feed, no check for a newer JupyterLab, no extension listing from PyPI.
c = get_config()  # noqa: F821 (Jupyter provides get_config)

c.LabApp.news_url = None
c.LabApp.check_for_updates_class = "jupyterlab.NeverCheckForUpdate"
c.LabApp.extension_manager = "readonly"
# Only this machine can reach the server.
c.ServerApp.ip = "127.0.0.1"
