"""The one place that writes XML: ElementTree escapes every name and value, indents the
tree and always writes the same bytes for the same tree."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..spatial import fmt


def element(parent: ET.Element | None, tag: str, **attributes) -> ET.Element:
    """A new element (under `parent` if given); float and sequence values as shortest
    round-trip text (spatial.fmt), so the same numbers give the same bytes."""
    values = {k.rstrip("_"): _text(v) for k, v in attributes.items() if v is not None}
    return ET.Element(tag, values) if parent is None else ET.SubElement(parent, tag, values)


def _text(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return fmt([value])
    return fmt(value)


def document(root: ET.Element, comment: str) -> str:
    """The XML text of a tree, with its declaration and a comment saying who wrote it."""
    root.insert(0, ET.Comment(f" {comment} "))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
