"""Reading the reports' SVG figures back as a reader would (test helpers): the XML tree, each
axis' data-to-pixel map recovered from its tick labels, and the points of a path."""

import re
import xml.etree.ElementTree as ET

import numpy as np

SVG_NS = "http://www.w3.org/2000/svg"
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
_COMMAND = re.compile(r"([MLHVZmlhvzaA])([^MLHVZmlhvzaA]*)")


def parse(svg: str) -> ET.Element:
    """The <svg> root of well-formed SVG text (raises on anything else)."""
    root = ET.fromstring(svg)
    assert root.tag == f"{{{SVG_NS}}}svg", root.tag
    return root


def find(root: ET.Element, tag: str, cls: str | None = None, **attrs: str) -> list[ET.Element]:
    """Every `tag` element with `cls` among its classes and the given attributes."""
    out = []
    for el in root.iter(f"{{{SVG_NS}}}{tag}"):
        if cls is not None and cls not in (el.get("class") or "").split():
            continue
        if all(el.get(k.replace("_", "-")) == v for k, v in attrs.items()):
            out.append(el)
    return out


def ticks(root: ET.Element, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """(values, pixel positions) of the `axis` ('x'|'y') ticks: labels read as numbers,
    positions from the tick marks."""
    (group,) = find(root, "g", f"{axis}-ticks")
    marks = group.find(f"{{{SVG_NS}}}path").get("d")
    starts = np.array([[float(v) for v in _NUMBER.findall(m)[:2]]
                       for m in marks.split("M")[1:]])
    values = np.array([float(t.text) for t in group.iter(f"{{{SVG_NS}}}text")])
    return values, starts[:, 0 if axis == "x" else 1]


def axis_map(root: ET.Element, axis: str):
    """The pixel -> data function of `axis`, fitted to its tick labels (which must lie on one
    line: the axis is linear)."""
    values, px = ticks(root, axis)
    slope, offset = np.polyfit(values, px, 1)
    np.testing.assert_allclose(slope * values + offset, px, atol=0.06)
    return lambda p: (np.asarray(p, dtype=np.float64) - offset) / slope


def subpaths(d: str) -> list[np.ndarray]:
    """The absolute (n, 2) vertices of each subpath of a path made of M/L (and implicit
    line-to) commands."""
    out: list[list[list[float]]] = []
    for cmd, args in _COMMAND.findall(d):
        assert cmd in "ML", f"not a polyline: {cmd}"
        nums = [float(v) for v in _NUMBER.findall(args)]
        pairs = [nums[i:i + 2] for i in range(0, len(nums), 2)]
        if cmd == "M":
            out.append(pairs)
        else:
            out[-1] += pairs
    return [np.array(p) for p in out]


def move_points(d: str) -> np.ndarray:
    """(n, 2) the point after each M of a path: the marker centres of a marker path."""
    return np.array([[float(v) for v in _NUMBER.findall(m)[:2]] for m in d.split("M")[1:]])
