"""A tiny, tolerant reader for the subset of YAML used by icepd scene files.

No YAML library is allowed, so this handles just what scenes use: block mappings,
block sequences ("- item", including "- key: value" items), flow mappings {a: 1, b: [1, 2]},
flow sequences (possibly spanning lines), plain/quoted scalars and '#' comments. Anchors,
tags, multi-document streams and block scalars (| >) are not supported: callers treat a
parse failure as "scene information unavailable" and ask for command-line values instead.
"""

import re


class YamlSubsetError(ValueError):
    pass


def _strip_comment(line):
    out, quote = [], None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1] in " \t"):
            break
        out.append(ch)
    return "".join(out).rstrip()


_NUM = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def scalar(text):
    t = text.strip()
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    if _NUM.match(t):
        return float(t) if any(c in t for c in ".eE") else int(t)
    low = t.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("null", "~", ""):
        return None
    return t


class _Flow:
    """Recursive-descent parser for flow collections."""

    def __init__(self, text):
        self.s, self.i = text, 0

    def ws(self):
        while self.i < len(self.s) and self.s[self.i] in " \t\r\n":
            self.i += 1

    def value(self):
        self.ws()
        if self.i >= len(self.s):
            raise YamlSubsetError("unexpected end of flow value")
        c = self.s[self.i]
        if c == "[":
            self.i += 1
            items = []
            while True:
                self.ws()
                if self.s[self.i:self.i + 1] == "]":
                    self.i += 1
                    return items
                items.append(self.value())
                self.ws()
                c = self.s[self.i:self.i + 1]
                self.i += 1
                if c == "]":
                    return items
                if c != ",":
                    raise YamlSubsetError("expected ',' or ']' in %r" % self.s)
        if c == "{":
            self.i += 1
            out = {}
            while True:
                self.ws()
                if self.s[self.i:self.i + 1] == "}":
                    self.i += 1
                    return out
                key = self.token(":")
                if self.s[self.i:self.i + 1] != ":":
                    raise YamlSubsetError("expected ':' in %r" % self.s)
                self.i += 1
                out[str(scalar(key))] = self.value()
                self.ws()
                c = self.s[self.i:self.i + 1]
                self.i += 1
                if c == "}":
                    return out
                if c != ",":
                    raise YamlSubsetError("expected ',' or '}' in %r" % self.s)
        return scalar(self.token(",]}"))

    def token(self, stops):
        self.ws()
        start = self.i
        if self.i < len(self.s) and self.s[self.i] in "'\"":
            q = self.s[self.i]
            end = self.s.find(q, self.i + 1)
            if end < 0:
                raise YamlSubsetError("unterminated quote")
            self.i = end + 1
            return self.s[start:self.i]
        while self.i < len(self.s) and self.s[self.i] not in stops:
            if self.s[self.i] == ":" and ":" in stops and not (
                    self.i + 1 < len(self.s) and self.s[self.i + 1] not in " \t"):
                self.i += 1  # "a:b" is part of a plain scalar
                continue
            self.i += 1
        return self.s[start:self.i].strip()


def _flow(text):
    p = _Flow(text)
    v = p.value()
    p.ws()
    if p.i != len(p.s):
        raise YamlSubsetError("trailing text after flow value: %r" % text)
    return v


def _split_key(text):
    """'key: rest' -> (key, rest) or None if the line is not a mapping entry."""
    m = re.match(r"^(\"[^\"]*\"|'[^']*'|[^\s:'\"\[\]{},][^:]*?)\s*:(\s+|$)(.*)$", text)
    if not m:
        return None
    return str(scalar(m.group(1))), m.group(3)


def _logical_lines(text):
    """(indent, content) per line, joining flow collections that span lines."""
    out, buf, depth, ind = [], "", 0, 0
    for raw in text.splitlines():
        line = _strip_comment(raw.replace("\t", "    "))
        if not line.strip():
            continue
        if line.strip() in ("---", "..."):
            continue
        if depth == 0:
            ind = len(line) - len(line.lstrip())
            buf = line.strip()
        else:
            buf += " " + line.strip()
        depth = 0
        quote = None
        for ch in buf:
            if quote:
                quote = None if ch == quote else quote
            elif ch in "'\"":
                quote = ch
            elif ch in "[{":
                depth += 1
            elif ch in "]}":
                depth -= 1
        if depth <= 0:
            out.append((ind, buf))
            depth = 0
    if depth > 0:
        raise YamlSubsetError("unbalanced brackets at end of document")
    return out


def loads(text):
    lines = _logical_lines(text)
    if not lines:
        return None
    value, pos = _block(lines, 0, lines[0][0])
    if pos != len(lines):
        raise YamlSubsetError("unexpected indentation near %r" % lines[pos][1])
    return value


def _inline(rest):
    rest = rest.strip()
    if rest.startswith("[") or rest.startswith("{"):
        return _flow(rest)
    if rest[:1] in "|>&*!":
        raise YamlSubsetError("unsupported YAML feature in %r" % rest)
    return scalar(rest)


def _block(lines, pos, indent):
    ind, content = lines[pos]
    if content.startswith("- ") or content == "-":
        seq = []
        while pos < len(lines) and lines[pos][0] == indent and (
                lines[pos][1].startswith("- ") or lines[pos][1] == "-"):
            item = lines[pos][1][1:].strip()
            if not item:
                pos += 1
                if pos < len(lines) and lines[pos][0] > indent:
                    v, pos = _block(lines, pos, lines[pos][0])
                else:
                    v = None
                seq.append(v)
                continue
            # "- key: value" starts a mapping whose indent is that of the key
            sub_indent = indent + (len(lines[pos][1]) - len(item))
            if _split_key(item) and not item.startswith(("[", "{")):
                lines[pos] = (sub_indent, item)
                v, pos = _block(lines, pos, sub_indent)
            else:
                v = _inline(item)
                pos += 1
            seq.append(v)
        return seq, pos
    kv = _split_key(content)
    if kv is None:
        if len(lines) == 1 or pos == len(lines) - 1:
            return _inline(content), pos + 1
        raise YamlSubsetError("cannot parse line %r" % content)
    out = {}
    while pos < len(lines) and lines[pos][0] == indent:
        kv = _split_key(lines[pos][1])
        if kv is None:
            raise YamlSubsetError("expected 'key: value', found %r" % lines[pos][1])
        key, rest = kv
        pos += 1
        if rest.strip():
            out[key] = _inline(rest)
        elif pos < len(lines) and (lines[pos][0] > indent or (
                lines[pos][0] == indent and lines[pos][1].startswith("-"))):
            out[key], pos = _block(lines, pos, lines[pos][0])
        else:
            out[key] = None
    return out, pos
