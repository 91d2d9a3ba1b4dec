"""Open every page of the built book in headless Chromium and check what a reader sees.

The book must be built first (``make book-strict``; ``make test`` runs this after it). The HTML
directory is ``$BOOK_HTML`` (default ``_build/html``); screenshots go to ``screenshots/`` beside
it (``_build/screenshots/<page>.png``). It is served over ``http://127.0.0.1`` because the search
page loads its index with JavaScript, which ``file://`` pages may not do.

The pages are discovered from the built HTML (the sidebar table of contents of every page,
followed until no new page turns up), never from a hard-coded list. For each page:

* it loads with no browser console message of level SEVERE (JavaScript errors, failed loads);
* every ``<img>`` has loaded, with a non-zero natural width;
* every animation made by ``tutorial_lib.gym_setup.frames_to_html`` (``div.tl-animation``
  around matplotlib's ``to_jshtml`` player) has at least two frames, shows an icon on each of
  its buttons, and changes frame (its slider's value and its image's source) within a second of
  clicking Play;
* every code cell whose output the executed notebook (``jupyter_execute/<page>.ipynb``) says is
  shown has a non-empty ``div.cell_output``, and no other cell has one;
* every link to the same site answers HTTP 200 and its ``#fragment`` names an id in the target;
* every formula (``.math``) has been typeset by MathJax (served from the book's own ``_static``:
  a CDN could not be reached offline);
* the download menu of every executed page offers its notebook (``_sources/<page>.ipynb``, the
  executed notebook itself), and the Colab button of a chapter page opens the chapter's lab
  notebook (``notebooks/0N_*_lab.ipynb``); other pages have no Colab button
  (``book/_ext/notebook_buttons.py``).

Each page is saved whole, however tall, as a screenshot.

The search test searches the DQN page's term ``replay`` and expects ``book/05_dqn`` among the
results when that page is in the build; while it is not, it searches Gymnasium setup's ``terminated``
and expects ``book/01_gym_setup``.

Nothing here skips: a missing build, browser or driver fails with what to run.
"""

import base64
import functools
import html.parser
import json
import math
import os
import posixpath
import re
import threading
import urllib.error
import urllib.parse
import urllib.request
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from chromium import start_chromium, stop_chromium, wait_for

REPO = Path(__file__).resolve().parents[2]
HTML_DIR = Path(os.environ.get("BOOK_HTML", REPO / "_build" / "html")).resolve()
SCREENSHOTS = HTML_DIR.parent / "screenshots"
EXECUTED = HTML_DIR.parent / "jupyter_execute"


# (page, term): the DQN page's search once it is built, Gymnasium setup's until then.
SEARCHES = [("book/05_dqn", "replay"), ("book/01_gym_setup", "terminated")]

# Console messages of level SEVERE that are not the book's fault, each with its reason. Anything
# else fails the test.
IGNORED_CONSOLE = [
    # sphinx-thebe 0.3.1 registers its inline config script with app.add_js_file(None, body=...)
    # after the builder started; Sphinx 7.4 then emits it twice (once as filename None, once as
    # "" from the registry, which its de-duplication sees as different), so the second
    # `const THEBE_JS_URL` is a redeclaration. The first copy ran; nothing on the page needs
    # the second. Not fixable from _config.yml; it is a Sphinx / sphinx-thebe bug.
    r"Uncaught SyntaxError: Identifier 'THEBE_JS_URL' has already been declared",
    # Chrome asks the server root for /favicon.ico by itself; the book declares no favicon.
    r"/favicon\.ico - Failed to load resource: the server responded with a status of 404",
]


# ---------------------------------------------------------------- the built book, read as files


class _Links(html.parser.HTMLParser):
    """Collect the ids of a page, its meta refresh target and its sidebar toc links."""

    def __init__(self):
        super().__init__()
        self.ids, self.toc, self.refresh = set(), [], None
        self._nav_depth = 0  # > 0 while inside <nav class="... bd-docs-nav ...">

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        if tag == "a" and attrs.get("name"):
            self.ids.add(attrs["name"])
        classes = (attrs.get("class") or "").split()
        if tag == "meta" and (attrs.get("http-equiv") or "").lower() == "refresh":
            match = re.search(r"url=(\S+)", attrs.get("content") or "", re.IGNORECASE)
            self.refresh = match and match.group(1).strip("'\"")
        if tag == "nav":
            if self._nav_depth or "bd-docs-nav" in classes:
                self._nav_depth += 1
        elif tag == "a" and self._nav_depth and "internal" in classes and attrs.get("href"):
            self.toc.append(attrs["href"])

    def handle_endtag(self, tag):
        if tag == "nav" and self._nav_depth:
            self._nav_depth -= 1


@functools.cache
def parse_html(relpath):
    """Parse ``HTML_DIR / relpath`` (a posix path) once."""
    parser = _Links()
    parser.feed((HTML_DIR / relpath).read_text(encoding="utf-8"))
    return parser


def discover_pages():
    """Return the toc's pages as posix paths without ``.html``, root first.

    Raises:
        FileNotFoundError: when there is no built book at ``HTML_DIR``.
    """
    index = HTML_DIR / "index.html"
    if not index.is_file():
        raise FileNotFoundError(
            f"no built book at {HTML_DIR} (no index.html): build it first with "
            "`make book-strict`, or point BOOK_HTML at a build's _build/html"
        )
    root = parse_html("index.html").refresh or "index.html"
    pages, todo = [], [posixpath.normpath(root)]
    while todo:
        page = todo.pop(0)
        if page in pages:
            continue
        pages.append(page)
        for href in parse_html(page).toc:
            target = urllib.parse.urlsplit(href).path
            if target:  # "#" is the page itself
                todo.append(posixpath.normpath(posixpath.join(posixpath.dirname(page), target)))
    return [p.removesuffix(".html") for p in pages]


def pytest_generate_tests(metafunc):
    if "page" in metafunc.fixturenames:
        try:
            pages = discover_pages()
        except FileNotFoundError as error:
            # A parameter that fails, so a missing build is a failure and never an empty skip.
            pages = [pytest.param(str(error), id="no-built-book")]
        metafunc.parametrize("page", pages)


def expected_outputs(page):
    """For each code cell the page shows, whether it shows an output (from the executed notebook).

    Pages that are not notebooks (plain Markdown) have no executed notebook and no code cells.
    """
    path = EXECUTED / f"{page}.ipynb"
    if not path.is_file():
        return []
    shown = []
    for cell in json.loads(path.read_text(encoding="utf-8"))["cells"]:
        if cell["cell_type"] != "code":
            continue
        tags = set(cell.get("metadata", {}).get("tags", []))
        if "remove-cell" in tags:
            continue
        outputs = []
        for out in cell.get("outputs", []):
            if "scrapbook" in out.get("metadata", {}):  # a glue(..., display=False) record
                continue
            if out["output_type"] == "stream" and f"remove-{out['name']}" in tags:
                continue
            outputs.append(out)
        shown.append(bool(outputs) and "remove-output" not in tags)
    return shown


# ---------------------------------------------------------------- server and browser


@pytest.fixture(scope="session")
def site():
    """Serve ``HTML_DIR`` on a free localhost port; yield its base URL."""
    if not (HTML_DIR / "index.html").is_file():
        pytest.fail(f"no built book at {HTML_DIR}: run `make book-strict` first", pytrace=False)

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), partial(Quiet, directory=str(HTML_DIR)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


@pytest.fixture(scope="session")
def driver():
    """Headless Chromium (tests/browser/chromium.py)."""
    browser, profile = start_chromium()
    yield browser
    stop_chromium(browser, profile)


def severe_console(browser):
    """Console messages of level SEVERE since the last call (reading the log empties it)."""
    return [
        entry["message"]
        for entry in browser.get_log("browser")
        if entry["level"] == "SEVERE"
        and not any(re.search(pattern, entry["message"]) for pattern in IGNORED_CONSOLE)
    ]


def content_height(browser):
    """The height of the page's content in CSS pixels (Chrome DevTools' layout metrics)."""
    metrics = browser.execute_cdp_cmd("Page.getLayoutMetrics", {})
    return math.ceil((metrics.get("cssContentSize") or metrics["contentSize"])["height"])


def screenshot(browser, page):
    """Save the whole page, however tall, as ``SCREENSHOTS/<page>.png``.

    The page is laid out in a viewport 1280 pixels wide and as tall as its content (Chrome
    DevTools' device metrics override: the sticky sidebars and the footer then sit where a
    reader scrolling down would see them), captured, and given back its 1280 x 900 window.
    """
    path = SCREENSHOTS / f"{page}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    height = content_height(browser)
    try:
        for _ in range(3):  # a taller viewport can lengthen the layout: grow until it fits
            browser.execute_cdp_cmd(
                "Emulation.setDeviceMetricsOverride",
                {"width": 1280, "height": height, "deviceScaleFactor": 1, "mobile": False},
            )
            grown = content_height(browser)
            if grown <= height:
                break
            height = grown
        shot = browser.execute_cdp_cmd("Page.captureScreenshot", {"format": "png"})
    finally:
        browser.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})
    path.write_bytes(base64.b64decode(shot["data"]))
    return path


# ---------------------------------------------------------------- link checking


@functools.cache
def fetch_status(url):
    """HTTP status of a same-site URL (without fragment)."""
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return response.status
    except urllib.error.HTTPError as error:
        return error.code


def broken_links(base, hrefs):
    """Return a description of each same-site link in ``hrefs`` that does not resolve."""
    problems = []
    for href in sorted(set(hrefs)):
        if not href.startswith(base):
            continue  # another site, or mailto:/javascript:
        url, _, fragment = href.partition("#")
        status = fetch_status(url)
        if status != 200:
            problems.append(f"{href}: HTTP {status}")
            continue
        if not fragment:
            continue
        relpath = urllib.parse.unquote(urllib.parse.urlsplit(url).path).lstrip("/")
        if not relpath or relpath.endswith("/"):
            relpath += "index.html"
        if not relpath.endswith(".html"):
            problems.append(f"{href}: a #fragment on a file that is not a page")
        elif urllib.parse.unquote(fragment) not in parse_html(relpath).ids:
            problems.append(f"{href}: no element with id {urllib.parse.unquote(fragment)!r}")
    return problems


# ---------------------------------------------------------------- the tests


def test_toc_lists_the_chapters():
    pages = discover_pages()
    assert pages[0] == "book/index", pages
    assert "book/01_gym_setup" in pages, pages
    assert len(pages) == len(set(pages))


PAGE_STATE = """
const imgs = Array.from(document.images);
return {
  images: imgs.map(i => ({src: i.src.slice(0, 80), complete: i.complete, width: i.naturalWidth})),
  animations: document.querySelectorAll("div.tl-animation").length,
  cells: Array.from(document.querySelectorAll("div.cell")).map(c => {
    const out = c.querySelector("div.cell_output");
    return out !== null && out.innerHTML.trim().length > 0;
  }),
  links: Array.from(document.querySelectorAll("a[href]")).map(a => a.href),
};
"""

IMAGES_LOADED = "return Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)"

# matplotlib's player (matplotlib/_animation_data.py): <img id="_anim_img<id>">, a slider
# <input class="anim-slider" id="_anim_slider<id>">, buttons in div.anim-buttons (titled "Play",
# "Pause", ...) and its JavaScript object, the global anim<id>, made by a setTimeout(0) after
# the page's script ran; its set_frame(k) sets both the image's src and the slider's value.
ANIMATION_STATE = """
const root = arguments[0];
const img = root.querySelector("img[id^='_anim_img']");
const slider = root.querySelector("input.anim-slider[id^='_anim_slider']");
if (img === null || slider === null) return {markup: false};
const player = window["anim" + img.id.slice("_anim_img".length)];
const icons = Array.from(root.querySelectorAll(".anim-buttons button")).map(b =>
  Array.from(b.querySelectorAll("svg, i")).some(i => i.getBoundingClientRect().width > 0));
return {
  markup: true,
  ran: Boolean(player && player.frames && img.getAttribute("src")),
  frames: player && player.frames ? player.frames.length : 0,
  slider: slider.value,
  src: img.src,
  buttons: icons.length,
  icons: icons.filter(Boolean).length,
};
"""

# The player exists and every button shows its icon (or the markup is not the player's at all).
ANIMATION_READY = f"""
const s = (function () {{ {ANIMATION_STATE} }}).apply(null, arguments);
return s.markup === false || (s.ran && s.icons === s.buttons);
"""

FRAME_CHANGED = """
const [root, before, src] = arguments;
return root.querySelector("input.anim-slider").value !== before
  && root.querySelector("img[id^='_anim_img']").src !== src;
"""


UNTYPESET_MATH = """
return Array.from(document.querySelectorAll(".math"))
  .filter(m => m.querySelector("mjx-container") === null).length;
"""


def untypeset_math(browser):
    """How many formulas MathJax has not typeset (after waiting up to 15 s for it).

    Returns:
        0 when all are typeset, else their number (a string saying so when MathJax never loaded).
    """
    if browser.execute_script(UNTYPESET_MATH) == 0:
        return 0
    if not browser.execute_script("return Boolean(window.MathJax && window.MathJax.startup)"):
        return f"{browser.execute_script(UNTYPESET_MATH)} (MathJax itself did not load)"
    wait_for(browser, UNTYPESET_MATH.replace("return", "return 0 ==", 1), 15)
    return browser.execute_script(UNTYPESET_MATH)


HEADER_BUTTONS = """
const links = selector => Array.from(document.querySelectorAll(selector + " a[href]")).map(a => ({
  href: a.href,
  text: a.textContent.trim(),
  tooltip: a.getAttribute("data-bs-original-title") || a.getAttribute("title") || "",
}));
return {downloads: links(".dropdown-download-buttons"), launches: links(".dropdown-launch-buttons")};
"""

CHAPTER_PAGE = re.compile(r"^book/\d\d_([^/]+)$")


def lab_of(topic):
    """The lab notebook of a chapter's topic (``LAB_OF_CHAPTER`` of ``book/_ext/notebook_buttons.py``)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "notebook_buttons", REPO / "book" / "_ext" / "notebook_buttons.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.LAB_OF_CHAPTER[topic]


COLAB_LAB = re.compile(
    r"^https://colab\.research\.google\.com/github/[^/]+/[^/]+/blob/[^/]+/notebooks/([^/]+)$"
)


@functools.cache
def fetch_bytes(url):
    """The body of a same-site URL."""
    with urllib.request.urlopen(url, timeout=30) as response:
        return response.read()


def check_header_buttons(browser, page):
    """The download menu's notebook and the Colab button; return the problems found."""
    buttons = browser.execute_script(HEADER_BUTTONS)
    problems = []
    executed = EXECUTED / f"{page}.ipynb"
    if executed.is_file():
        notebooks = [b["href"] for b in buttons["downloads"] if b["href"].endswith(".ipynb")]
        wanted = f"_sources/{page}.ipynb"
        if [urllib.parse.urlsplit(href).path.lstrip("/") for href in notebooks] != [wanted]:
            problems.append(f"download menu offers {notebooks}, not the notebook {wanted}")
        elif fetch_status(notebooks[0]) != 200:
            problems.append(f"download {notebooks[0]}: HTTP {fetch_status(notebooks[0])}")
        elif fetch_bytes(notebooks[0]) != executed.read_bytes():
            problems.append(f"download {notebooks[0]} is not the executed notebook {executed}")
    colab = [b for b in buttons["launches"] if "colab.research.google.com" in b["href"]]
    chapter = CHAPTER_PAGE.match(page)
    if not chapter:
        if colab:
            problems.append(f"a page without a lab has a Colab button: {colab}")
        return problems
    lab = lab_of(chapter.group(1))
    if lab is None:  # a chapter without a lab
        if colab:
            problems.append(f"a chapter without a lab has a Colab button: {colab}")
        return problems
    labs = [lab] if (REPO / "notebooks" / lab).is_file() else []
    if len(colab) != 1:
        return problems + [f"{len(colab)} Colab buttons, expected one opening {labs}"]
    match = COLAB_LAB.match(colab[0]["href"])
    if not match or [match.group(1)] != labs:
        problems.append(f"the Colab button opens {colab[0]['href']}, not the lab {labs}")
    if "lab" not in (colab[0]["text"] + colab[0]["tooltip"]).lower():
        problems.append(f"the Colab button does not say it opens the lab: {colab[0]}")
    return problems


def check_animations(browser):
    """Click Play on each animation; return the ones that did not advance within a second."""
    problems = []
    animations = browser.find_elements("css selector", "div.tl-animation")
    for k, root in enumerate(animations):
        browser.execute_script("arguments[0].scrollIntoView({block: 'center'})", root)
        # The player is made by a setTimeout(0), and the theme's Font Awesome replaces the
        # buttons' <i> icons by <svg> ones on its own time: give both a few seconds.
        wait_for(browser, ANIMATION_READY, 5, root)
        state = browser.execute_script(ANIMATION_STATE, root)
        if not state["markup"]:
            problems.append(f"animation {k}: no img#_anim_img* or input.anim-slider in it")
            continue
        if not state["ran"]:
            problems.append(f"animation {k}: its script never ran (no anim* player, no image)")
            continue
        if state["frames"] < 2:
            problems.append(f"animation {k}: {state['frames']} frame(s), nothing to play")
            continue
        if state["buttons"] == 0 or state["icons"] != state["buttons"]:
            problems.append(
                f"animation {k}: {state['icons']} of its {state['buttons']} buttons show an icon"
            )
        root.find_element("css selector", ".anim-buttons button[title='Play']").click()
        advanced = wait_for(browser, FRAME_CHANGED, 1.0, root, state["slider"], state["src"])
        # pause again, so the page is still while the screenshot is taken
        root.find_element("css selector", ".anim-buttons button[title='Pause']").click()
        if not advanced:
            problems.append(
                f"animation {k}: still on frame {state['slider']} one second after clicking Play"
            )
    return problems


def test_page(page, site, driver):
    """Load one page and check its console, images, animations, code outputs and links."""
    if page.startswith("no built book"):
        pytest.fail(page, pytrace=False)
    driver.get_log("browser")  # drop messages from the previous page
    driver.get(site + page + ".html")
    images_ok = wait_for(driver, IMAGES_LOADED, 10)
    state = driver.execute_script(PAGE_STATE)
    problems = []

    if not images_ok:
        bad = [i for i in state["images"] if not (i["complete"] and i["width"] > 0)]
        problems += [f"image not loaded after 10 s: {i['src']}" for i in bad]

    expected = expected_outputs(page)
    if state["cells"] != expected:
        problems.append(
            "code cells with an output, in page order: "
            f"page shows {state['cells']}, executed notebook has {expected}"
        )
    if any(expected) and not driver.find_elements("css selector", "div.cell_output"):
        problems.append("no div.cell_output at all on a page whose cells have outputs")

    problems += check_header_buttons(driver, page)
    problems += check_animations(driver)
    problems += broken_links(site, state["links"])
    untypeset = untypeset_math(driver)
    if untypeset:
        problems.append(f"{untypeset} formula(s) (.math) not typeset by MathJax")
    problems += [f"console SEVERE: {m}" for m in severe_console(driver)]

    shot = screenshot(driver, page)
    assert shot.stat().st_size > 10_000, f"{shot} is suspiciously small: a blank page?"
    assert not problems, f"{page}.html:\n  " + "\n  ".join(problems)


def test_search_finds_the_chapter(site, driver):
    """The built search finds the DQN page by "replay" (Gymnasium setup by "terminated" until then)."""
    pages = discover_pages()
    choices = [(p, t) for p, t in SEARCHES if p in pages]
    assert choices, f"none of the search pages {[p for p, _ in SEARCHES]} is in the toc {pages}"
    page, term = choices[0]
    driver.get_log("browser")
    driver.get(f"{site}search.html?q={urllib.parse.quote(term)}")
    found = wait_for(
        driver,
        """const links = document.querySelectorAll("#search-results ul.search li a");
           const done = document.querySelector("#search-results .search-summary");
           // an object, so that "finished with no result" is not mistaken for "not finished"
           return done && done.textContent.trim() ? {links: Array.from(links).map(a => a.href)}
                                                  : null;""",
        30,
    )
    assert found is not None, f"search for {term!r} never finished (30 s)"
    targets = {urllib.parse.urlsplit(href).path.lstrip("/") for href in found["links"]}
    assert f"{page}.html" in targets, f"search for {term!r} lists {sorted(targets)}, not {page}"
    assert severe_console(driver) == []


def test_the_teaching_page_offers_each_labs_student_copy(site, driver):
    """The page's download links serve the student copies `make labs` wrote, without answers."""
    driver.get(site + "book/teaching.html")
    links = [a.get_attribute("href") for a in driver.find_elements("css selector", "a.download")]
    labs = sorted(p.name for p in (REPO / "notebooks").glob("*_lab.ipynb"))
    assert sorted(posixpath.basename(urllib.parse.urlsplit(h).path) for h in links) == labs
    for href in links:
        name = posixpath.basename(urllib.parse.urlsplit(href).path)
        released = HTML_DIR.parent / "labs" / "release" / name.removesuffix(".ipynb") / name
        body = fetch_bytes(href)
        assert body == released.read_bytes(), f"{href} is not the student copy {released}"
        assert b"BEGIN SOLUTION" not in body and b"NotImplementedError" in body, href


# The diagrams drawn by code, and the two lab widgets that also exist without a kernel (players
# of precomputed frames): (page, id of the section that holds it, what it is).
DIAGRAMS = [
    ("book/01_gym_setup", "what-reinforcement-learning-is", "the agent-environment loop"),
    ("book/05_dqn", "how-a-dqn-learns", "the DQN data flow"),
    ("book/07_swing", "the-environment", "the swing's bodies"),
]
WIDGETS = [
    ("book/03_bellman", "bellman-stepper", "the Bellman step-through"),
    ("book/03_bellman", "bellman-explorer", "the epsilon-schedule explorer"),
]

SECTION = """
const anchor = document.getElementById(arguments[0]);
if (anchor === null) return null;
if (anchor.tagName === "SECTION") return anchor;
// a label before a heading is an empty <span id=...> just before its <section>
const next = anchor.nextElementSibling;
if (next !== null && next.tagName === "SECTION") return next;
return anchor.closest("section");
"""

SLIDE_TO = """
const [root, value] = arguments;
const slider = root.querySelector("input.anim-slider");
slider.value = value;
slider.dispatchEvent(new Event("input", {bubbles: true}));
return {value: slider.value, src: root.querySelector("img[id^='_anim_img']").src,
        max: slider.max};
"""


def section_of(driver, site, page, anchor):
    driver.get(site + page + ".html")
    wait_for(driver, IMAGES_LOADED, 10)
    section = driver.execute_script(SECTION, anchor)
    assert section is not None, f"{page}.html has no section #{anchor}"
    return section


@pytest.mark.parametrize(("doc", "anchor", "what"), DIAGRAMS)
def test_diagram_drawn_by_code_is_on_its_page(doc, anchor, what, site, driver):
    section = section_of(driver, site, doc, anchor)
    images = section.find_elements("css selector", "div.cell_output img")
    sizes = [driver.execute_script("return arguments[0].naturalWidth", img) for img in images]
    assert sizes and sizes[0] > 300, f"{what}: no drawn image in #{anchor} of {doc} ({sizes})"


@pytest.mark.parametrize(("doc", "anchor", "what"), WIDGETS)
def test_kernel_free_widget_follows_its_slider(doc, anchor, what, site, driver):
    section = section_of(driver, site, doc, anchor)
    players = section.find_elements("css selector", "div.tl-animation")
    assert players, f"{what}: no frame player in #{anchor} of {doc}"
    root = players[0]
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", root)
    assert wait_for(driver, ANIMATION_READY, 5, root), f"{what}: the player never started"
    first = driver.execute_script(SLIDE_TO, root, 0)
    last = driver.execute_script(SLIDE_TO, root, int(first["max"]))
    again = driver.execute_script(SLIDE_TO, root, 0)
    assert int(first["max"]) >= 5, f"{what}: only {first['max']} frames"
    assert last["src"] != first["src"], f"{what}: moving the slider did not change the picture"
    assert again["src"] == first["src"], f"{what}: the slider's first frame is not stable"
    assert severe_console(driver) == []


# ------------------------------------------------- the chapters' quizzes and hidden solutions

CHAPTER = re.compile(r"book/\d\d_")

QUIZ_STATE = """
const quiz = arguments[0];
const choices = Array.from(quiz.querySelectorAll("div.quiz-choice"));
return {verdict: quiz.querySelector("p.quiz-verdict").textContent,
        right: choices.map(c => c.classList.contains("quiz-right")),
        wrong: choices.map(c => c.classList.contains("quiz-wrong")),
        shown: choices.map(c => c.querySelector("div.quiz-feedback").offsetHeight > 0)};
"""


def click(driver, element):
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", element)
    element.click()  # a real click at the element's centre, as a reader's


def test_every_quiz_answers_a_wrong_choice_and_the_right_one(page, site, driver):
    """Each question, answered wrongly then rightly, says so and shows only that choice's reason."""
    if page.startswith("no built book"):
        pytest.fail(page, pytrace=False)
    driver.get(site + page + ".html")
    quizzes = driver.find_elements("css selector", "div.quiz")
    if CHAPTER.match(page):
        assert len(quizzes) >= 4, f"{page}: {len(quizzes)} quiz questions, at least 4 wanted"
    for k, quiz in enumerate(quizzes):
        choices = quiz.find_elements("css selector", "div.quiz-choice")
        flags = [c.get_attribute("data-correct") for c in choices]
        assert flags.count("true") == 1, f"{page} quiz {k}: correct flags {flags}"
        right, wrong = flags.index("true"), flags.index("false")
        before = driver.execute_script(QUIZ_STATE, quiz)
        assert before["verdict"] == "" and not any(before["shown"]), (
            f"{page} quiz {k} answered already"
        )
        click(driver, choices[wrong])
        state = driver.execute_script(QUIZ_STATE, quiz)
        assert state["verdict"].startswith("Not quite"), f"{page} quiz {k}: {state['verdict']!r}"
        assert state["wrong"][wrong] and not any(state["right"]), f"{page} quiz {k}: {state}"
        assert [i for i, s in enumerate(state["shown"]) if s] == [wrong], (
            f"{page} quiz {k}: {state}"
        )
        click(driver, choices[right])
        state = driver.execute_script(QUIZ_STATE, quiz)
        assert state["verdict"] == "Correct.", f"{page} quiz {k}: {state['verdict']!r}"
        assert state["right"][right] and not any(state["wrong"]), f"{page} quiz {k}: {state}"
        assert [i for i, s in enumerate(state["shown"]) if s] == [right], (
            f"{page} quiz {k}: {state}"
        )
    assert severe_console(driver) == []


SOLUTION_SHOWN = """
const body = arguments[0].querySelector("section, p:not(.admonition-title)");
return body !== null && body.offsetHeight > 0;
"""


def test_every_solution_is_hidden_until_asked_for(page, site, driver):
    """A chapter's exercises have solutions; each is hidden, and shows when its title is clicked."""
    if page.startswith("no built book"):
        pytest.fail(page, pytrace=False)
    driver.get(site + page + ".html")
    wait_for(driver, "return document.querySelector('button.toggle-button') !== null"
             " || document.querySelector('div.solution') === null", 10)  # fmt: skip
    solutions = driver.find_elements("css selector", "div.solution")
    if CHAPTER.match(page):
        assert len(solutions) >= 5, f"{page}: {len(solutions)} solutions, at least 5 wanted"
    for k, solution in enumerate(solutions):
        assert not driver.execute_script(SOLUTION_SHOWN, solution), f"{page}: solution {k} is shown"
        click(driver, solution.find_element("css selector", "button.toggle-button"))
        assert wait_for(driver, SOLUTION_SHOWN, 5, solution), f"{page}: solution {k} did not open"
    if solutions:
        # The link to its exercise in a solution's title jumps there, with no script error.
        link = solutions[0].find_element("css selector", ".admonition-title a")
        target = link.get_attribute("href").split("#")[1]
        click(driver, link)
        assert driver.execute_script("return location.hash") == f"#{target}"
    assert severe_console(driver) == []
