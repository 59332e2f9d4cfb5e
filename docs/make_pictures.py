#!/usr/bin/env python3
"""Makes the README's pictures: a screenshot of Lab 5's replay and its strikes plot.

Runs `diagrams/lab5_bell.py` with `--record` and `--plots` into a temporary folder, opens the
replay in headless Chromium and takes a screenshot, and writes both pictures, shrunk to a few
hundred pixels and a palette of colours so that they stay small in the repository, to
`docs/img/`:

    docs/img/lab5_replay.png    the arm over the bottle, the bell, B and the planned path
    docs/img/lab5_strikes.png   strikes against time, with the seed's, the other report's and
                                the scene's bound

Run it from anywhere with the project's Python (`.venv/bin/python docs/make_pictures.py`); it
needs `chromium` (or `chromium-browser`) on the PATH. `--duration` shortens the simulated run
(the replay's first seconds and the plot's time axis are then those of the shorter run).
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
IMAGE_FOLDER = ROOT / "docs" / "img"
LAB_SCRIPT = ROOT / "diagrams" / "lab5_bell.py"
WINDOW = (1000, 640)
# Virtual milliseconds the browser runs the page before the screenshot: long enough for the
# replay's scene to load and its animation to take the arm part of the way to B.
PAGE_TIME_MS = 6000
# Picture widths in the repository (pixels) and the palette size: enough to read, small to keep.
REPLAY_WIDTH = 800
PLOT_WIDTH = 900
PALETTE_COLOURS = 128
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--disable-quic", "--hide-scrollbars"]


def FindChromium() -> str:
    """The path of a Chromium executable.

    Raises:
        SystemExit: with a one-line message when none is on the PATH.
    """
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    raise SystemExit("error: no chromium or chromium-browser on the PATH (Debian: "
                     "apt-get install chromium)")


def RunLab5(folder: Path, duration: float | None) -> tuple[Path, Path]:
    """Runs Lab 5 with a replay and plots written into `folder`.

    Returns:
        (the replay's HTML file, the plots' folder).

    Raises:
        SystemExit: with the lab's own status when it fails (its error is already printed).
    """
    replay, plots = folder / "lab5_bell.html", folder / "plots"
    command = [sys.executable, str(LAB_SCRIPT), "--quiet", "--record", str(replay),
               "--plots", str(plots)]
    if duration is not None:
        command += ["--duration", repr(duration)]
    status = subprocess.run(command, cwd=ROOT).returncode
    if status != 0:
        raise SystemExit(status)
    return replay, plots


def Screenshot(chromium: str, html: Path, png: Path, profile: Path) -> None:
    """Opens `html` in headless Chromium and writes what the page shows to `png`.

    Raises:
        SystemExit: naming the page when the browser fails or writes nothing.
    """
    command = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
               f"--window-size={WINDOW[0]},{WINDOW[1]}",
               f"--virtual-time-budget={PAGE_TIME_MS}", f"--screenshot={png}", html.as_uri()]
    result = subprocess.run(command, timeout=300, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    if result.returncode != 0 or not png.exists():
        raise SystemExit(f"error: chromium could not take a screenshot of {html} "
                         f"(status {result.returncode})")


def SaveSmall(source: Path, destination: Path, width: int) -> int:
    """Writes `source` to `destination` at `width` pixels across, in a palette of colours.

    Returns:
        The size of the written file (bytes).
    """
    with Image.open(source) as image:
        image = image.convert("RGB")
        height = round(image.height * width / image.width)
        image = image.resize((width, height), Image.LANCZOS)
        image = image.quantize(colors=PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT)
        destination.parent.mkdir(parents=True, exist_ok=True)
        image.save(destination, optimize=True)
    return destination.stat().st_size


def _PositiveSeconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value <= 100.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 100] s, got {text}")
    return value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=_PositiveSeconds, metavar="S",
                        help="simulated seconds of Lab 5 (default: the scenario's, 100)")
    parser.add_argument("--out", type=Path, default=IMAGE_FOLDER, metavar="DIR",
                        help="where to write the pictures (default %(default)s)")
    args = parser.parse_args(argv)
    chromium = FindChromium()
    with tempfile.TemporaryDirectory(prefix="anno-pictures-") as temporary:
        folder = Path(temporary)
        replay, plots = RunLab5(folder, args.duration)
        screenshot = folder / "replay.png"
        Screenshot(chromium, replay, screenshot, folder / "profile")
        written = [
            (args.out / "lab5_replay.png", SaveSmall(screenshot, args.out / "lab5_replay.png",
                                                     REPLAY_WIDTH)),
            (args.out / "lab5_strikes.png",
             SaveSmall(plots / "lab5_strikes.png", args.out / "lab5_strikes.png", PLOT_WIDTH)),
        ]
    for path, size in written:
        print(f"wrote {path} ({size / 1000:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
