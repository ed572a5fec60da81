"""What every domain's picture (``ServerDomain.picture``) is built from: the SVG root with its
title, a caption line, and the document as text.

The documents are built with ``xml.etree.ElementTree``, which escapes every text and
attribute: a goal or an object name cannot inject markup into the page.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

SVG_NS = "http://www.w3.org/2000/svg"
ET.register_namespace("", SVG_NS)

CAPTION = 22
"""The height below a picture kept for its caption line."""


def document(width: float, height: float, label: str) -> ET.Element:
    """The ``<svg>`` root, labelled for screen readers and titled for a tooltip."""
    root = ET.Element(
        "svg",
        {
            "xmlns": SVG_NS,
            "viewBox": f"0 0 {width:g} {height:g}",
            "width": f"{width:g}",
            "height": f"{height:g}",
            "role": "img",
            "aria-label": label,
        },
    )
    ET.SubElement(root, "title").text = label
    return root


def caption(root: ET.Element, x: float, y: float, text: str) -> None:
    """A centred caption line whose baseline is at ``y``."""
    line = ET.SubElement(
        root,
        "text",
        {
            "x": f"{x:g}",
            "y": f"{y:g}",
            "text-anchor": "middle",
            "font-family": "sans-serif",
            "font-size": "12",
            "fill": "currentColor",
            "class": "caption",
        },
    )
    line.text = text


def to_text(root: ET.Element) -> str:
    return ET.tostring(root, encoding="unicode")
