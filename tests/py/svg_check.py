"""Parses SVG files with a real XML parser and prints, per file, the count of each element class.

    svg_check.py FILE...   ->  {"FILE": {"ok": true, "classes": {"trajectory": 1, ...}}, ...}
"""
import json
import sys
import xml.etree.ElementTree as ET

out = {}
for path in sys.argv[1:]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        out[path] = {"ok": False, "error": str(e)}
        continue
    classes = {}
    for el in root.iter():
        for c in (el.get("class") or "").split():
            classes[c] = classes.get(c, 0) + 1
    out[path] = {"ok": root.tag.endswith("svg"), "classes": classes}
print(json.dumps(out))
