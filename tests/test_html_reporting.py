"""The HTML report writer's pages in a real headless Chromium (desktop, phone, print)."""

from __future__ import annotations

from ehatrack.reporting.html import HtmlReport


def _report(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot([0, 200], [0, 100])
    png = tmp_path / "fig4_trajectory.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    rep = HtmlReport("ehatrack test report", "a page with every kind of block")
    rep.section("Settings")
    rep.settings({"plant": "twin", "config file": "-", "switching": "sign"})
    rep.section("Results")
    wide = [[f"controller {i}"] + [f"{0.1 * i * j:.4f}" for j in range(12)] for i in range(5)]
    rep.table(["name"] + [f"column {j} (mm)" for j in range(12)], wide, caption="A wide table", id="wide")
    rep.figure(png, "Fig. 4 - a figure")
    rep.section("Notes")
    rep.note("a note with `code`")
    rep.warning("a warning")
    return rep.write(tmp_path)[0]


def test_page_renders_on_desktop_and_phone_and_prints(chromium, tmp_path):
    page = _report(tmp_path)
    desk = chromium.open(page, width=1280, height=900, pdf=tmp_path / "print.pdf")
    assert desk.errors == []
    assert desk.title == "ehatrack test report"
    assert [(i["complete"], i["width"] > 0) for i in desk.images] == [(True, True)]
    assert desk.tables["wide"][0][0] == "name"
    assert desk.tables["wide"][2][:3] == ["controller 1", "0.0000", "0.1000"]
    assert (tmp_path / "print.pdf").read_bytes()[:5] == b"%PDF-"
    phone = chromium.open(page, width=390, height=844, mobile=True, screenshot=tmp_path / "phone.png")
    assert phone.errors == []
    # the page itself never scrolls sideways on a phone: wide tables scroll inside their box
    assert phone.scroll_width <= phone.client_width == 390
    # the figure shrinks to the screen
    assert 0 < phone.images[0]["shown"] <= 390


def test_checker_sees_broken_images_and_console_errors(chromium, tmp_path):
    """The browser check can fail: a missing image and a script error are reported."""
    bad = tmp_path / "bad.html"
    bad.write_text(
        "<!DOCTYPE html><html><head><title>bad</title></head><body>"
        '<img src="missing.png" alt="gone"><script>console.error("boom"); undefinedCall();</script></body></html>'
    )
    check = chromium.open(bad)
    assert check.images[0]["width"] == 0
    text = " ".join(check.errors)
    assert "boom" in text and "undefinedCall" in text and "missing.png" in text
