"""Save a picture of a running pvrelief viewer from headless Chromium, once the relief is drawn.

    python scripts/viewer-screenshot.py URL OUT.png [--chromium /usr/bin/chromium] [--timeout 120]

URL is the address ``pvrelief view`` prints (with its secret). ``chromium
--headless --screenshot`` alone captures the page before its first picture
("Loading..."); this waits until the analysis is done (the page's ``ready``
state), then for a picture of the view loaded after it and no further one
for a second (the full picture follows the quick one). Needs Playwright (the
test extra) and Debian's ``chromium``; Playwright downloads no browser.
"""

from __future__ import annotations

import argparse
import time

# Count the pictures the view has loaded: the remote view shows each one the server pushes as an <img>.
COUNT_PAINTS = """
window.__paints = 0;
document.addEventListener("load", (event) => {
  if (event.target.tagName === "IMG" && event.target.closest("#relief-view")) window.__paints += 1;
}, true);
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("url")
    parser.add_argument("output")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the relief")
    parser.add_argument("--size", type=int, nargs=2, default=(1280, 800), metavar=("W", "H"))
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, args=["--headless", "--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": args.size[0], "height": args.size[1]})
        page.add_init_script(COUNT_PAINTS)
        page.goto(args.url)
        page.wait_for_function("() => window.trame?.state?.get('ready') === true", timeout=args.timeout * 1000)
        count = page.evaluate("() => window.__paints")
        page.wait_for_function("(n) => window.__paints > n", arg=count, timeout=args.timeout * 1000)
        while True:  # until no picture has come for a second
            time.sleep(1.0)
            count, last = page.evaluate("() => window.__paints"), count
            if count == last:
                break
        page.screenshot(path=args.output)
        browser.close()
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
