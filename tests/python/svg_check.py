"""Parses each SVG given with a real XML parser and checks it is a drawing a
browser would show: an <svg> root with a size, drawn shapes, and the words
that label it. Usage: svg_check.py FILE WORD[,WORD...] [FILE WORDS]..."""
import sys

from lxml import etree

SVG = "{http://www.w3.org/2000/svg}"


def check(path, words):
    root = etree.parse(path).getroot()
    if root.tag not in ("svg", SVG + "svg"):
        return "%s: root is <%s>, not <svg>" % (path, root.tag)
    for attr in ("width", "height"):
        if float(str(root.get(attr, "0")).rstrip("px") or 0) <= 0:
            return "%s: no %s" % (path, attr)
    shapes = [e for e in root.iter() if isinstance(e.tag, str) and e.tag.split("}")[-1] in ("path", "polyline", "rect", "line", "circle", "polygon")]
    if len(shapes) < 5:
        return "%s: only %d shapes" % (path, len(shapes))
    text = " ".join("".join(e.itertext()) for e in root.iter() if isinstance(e.tag, str) and e.tag.split("}")[-1] == "text")
    missing = [w for w in words if w not in text]
    if missing:
        return "%s: labels %s missing (text: %s)" % (path, missing, text[:300])
    return None


args = sys.argv[1:]
errors = [check(args[i], [w for w in args[i + 1].split(",") if w]) for i in range(0, len(args), 2)]
errors = [e for e in errors if e]
for e in errors:
    print(e)
sys.exit(1 if errors else 0)
