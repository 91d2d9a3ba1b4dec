"""Headless Chromium for the browser tests, started offline with a fresh profile.

Both browser tests (the built book, the labs in JupyterLab) start it the same way. Nothing
here skips: a missing browser or driver fails with the command that installs it.
"""

import os
import shutil
import tempfile

import pytest

# Never let selenium download a driver or report usage: the build machine is offline.
os.environ.setdefault("SE_AVOID_STATS", "true")
os.environ.setdefault("SE_OFFLINE", "true")

from selenium import webdriver  # noqa: E402
from selenium.common.exceptions import TimeoutException  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
INSTALL = "apt-get update && apt-get install -y chromium chromium-driver"


def start_chromium(window_size="1280,900"):
    """Headless Chromium with a fresh profile, driven by Debian's chromedriver.

    Returns ``(browser, profile)``; :func:`stop_chromium` quits it and removes the profile.
    """
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not shutil.which(p)]
    if missing:
        pytest.fail(
            f"the browser test needs {' and '.join(missing)}; install them as root with:\n"
            f"    {INSTALL}\n(or run `make browser`, which does it when it can)",
            pytrace=False,
        )
    profile = tempfile.mkdtemp(prefix="book-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--window-size={window_size}",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    browser = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    browser.set_page_load_timeout(60)
    return browser, profile


def stop_chromium(browser, profile):
    browser.quit()
    shutil.rmtree(profile, ignore_errors=True)


def wait_for(browser, script, timeout, *args):
    """Poll a JavaScript expression until it returns something truthy; return it (or None)."""
    try:
        return WebDriverWait(browser, timeout, poll_frequency=0.05).until(
            lambda b: b.execute_script(script, *args)
        )
    except TimeoutException:
        return None
