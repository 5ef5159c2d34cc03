#!/usr/bin/env python3
"""Time OpenCV's MSER on the page that amb's text-detection bench uses.

amb's criterion bench ``cargo bench -p amb-textsearch --bench detect``
renders a 2048x1536 page (24 lines of 12-60 px text at 0, 90, 180 and -20
degrees over coloured artwork, with noise) and, with
``AMB_TEXT_BENCH_PAGE=page.png``, writes it as a grey PNG. This script runs
OpenCV's MSER (the same Nister-Stewenius linear-time flood, in C++) on that
file with amb's default parameters, one thread, and prints the median time
and the region count. amb's ``mser_both`` (both polarities) is the figure
to put beside it: OpenCV's ``detectRegions`` on a grey image floods the
image and its inverse.

Install (Python 3.11)::

    pip install opencv-python-headless numpy

Run::

    AMB_TEXT_BENCH_PAGE=/tmp/page.png cargo bench -p amb-textsearch --bench detect
    python3 bench/compare_mser.py /tmp/page.png

Parameters (amb's ``MserConfig::default()``): delta 5, min area 12 px, max
area 5 % of the image, max variation 0.5, min diversity 0.2.
"""

import statistics
import sys
import time

import cv2


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit(f"usage: {sys.argv[0]} page.png")
    cv2.setNumThreads(1)
    img = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE)
    if img is None:
        sys.exit(f"cannot read {sys.argv[1]}")
    h, w = img.shape
    mser = cv2.MSER_create(
        delta=5,
        min_area=12,
        max_area=int(0.05 * w * h),
        max_variation=0.5,
        min_diversity=0.2,
    )
    regions, _ = mser.detectRegions(img)  # warm-up
    times = []
    for _ in range(20):
        t = time.perf_counter()
        regions, _ = mser.detectRegions(img)
        times.append(time.perf_counter() - t)
    print(
        f"OpenCV {cv2.__version__} MSER, {w}x{h}, both polarities, one thread: "
        f"median {1000 * statistics.median(times):.0f} ms "
        f"(min {1000 * min(times):.0f} ms) over {len(times)} runs, {len(regions)} regions"
    )


if __name__ == "__main__":
    main()
