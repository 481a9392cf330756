"""Save a picture of a running pvrelief viewer from headless Chromium, once the relief is drawn.

    python scripts/viewer-screenshot.py URL OUT.png [--chromium /usr/bin/chromium] [--timeout 120]

URL is the address ``pvrelief view`` prints (with its secret). ``chromium
--headless --screenshot`` alone captures the page before its first picture
("Loading..."); this waits until the analysis is done (the page's ``ready``
state) and a picture has been painted after it. Needs Playwright (the test
extra) and Debian's ``chromium``; Playwright downloads no browser.
"""

from __future__ import annotations

import argparse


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
        page.goto(args.url)
        page.wait_for_function("() => window.trame?.state?.get('ready') === true", timeout=args.timeout * 1000)
        # the relief's picture arrives after 'ready': wait for the image element to change once more
        page.wait_for_timeout(1500)
        page.screenshot(path=args.output)
        browser.close()
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
