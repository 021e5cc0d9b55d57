"""`sweep report`'s index.html opened in a real headless browser: Debian's chromium, driven by
chromium-driver through selenium (the test extra; .ci/run installs both packages). Where no
browser is present the test skips and says why.

The report is the quick start's: its 8 runs are cells of the committed reproduction study
(the same configs, so the same run ids), copied out of the reproduction sweep that
tests/conftest.py names (QUICK_START_CELLS_OF)."""

import re
import shutil
from pathlib import Path

import pytest

from launcher.cli import main as sweep

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def chromium():
    try:
        from selenium import webdriver
    except ImportError:
        pytest.skip("selenium is not installed (it is in the test extra)")
    browser, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if browser is None or driver is None:
        pytest.skip("no chromium or chromedriver here (Debian: apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(options=options, service=webdriver.ChromeService(executable_path=driver))


@pytest.fixture(scope="module")
def quickstart_report(tmp_path_factory, quickstart_cells):
    cells = quickstart_cells.runs
    folder = tmp_path_factory.mktemp("results") / "quickstart"
    for path in cells["path"]:
        shutil.copytree(path, folder / Path(path).name)
    out = tmp_path_factory.mktemp("copied-off-the-cluster") / "report"
    assert sweep(["report", str(folder), "--out", str(out), "--no-progress"]) == 0
    shutil.rmtree(folder)  # the report folder stands alone
    return out


def markdown_tables(text: str) -> list[list[str]]:
    """The numbers of each Markdown table of `text`, row by row, as strings."""
    tables, current = [], None
    for line in text.splitlines():
        if line.startswith("|"):
            if re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", line.strip()):
                continue
            current = current if current is not None else []
            current += NUMBER.findall(line)
        elif current is not None:
            tables.append(current)
            current = None
    if current is not None:
        tables.append(current)
    return tables


def test_the_report_page_opens_in_a_browser_whole_and_self_contained(quickstart_report):
    from selenium.webdriver.common.by import By

    page = quickstart_report / "index.html"
    driver = chromium()
    try:
        driver.get(page.as_uri())
        assert driver.title.startswith("Report")
        images = driver.find_elements(By.TAG_NAME, "img")
        assert len(images) >= 4  # the quick start's curves, sensitivity and histograms
        for img in images:
            width = driver.execute_script("return arguments[0].complete && arguments[0].naturalWidth", img)
            assert width and width > 0, img.get_attribute("src")
        links = [a.get_attribute("href") for a in driver.find_elements(By.TAG_NAME, "a")]
        assert links
        for href in links:
            assert href.startswith("file://"), href  # relative in the page, so no network
            target = Path(href.removeprefix("file://").split("#")[0])
            assert target.is_file() and quickstart_report in target.parents, href
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, errors
        shown = [NUMBER.findall(t.text) for t in driver.find_elements(By.TAG_NAME, "table")]
    finally:
        driver.quit()
    written = markdown_tables((quickstart_report / "index.md").read_text())
    assert shown == written and len(shown) >= 2  # the same tables, number for number
