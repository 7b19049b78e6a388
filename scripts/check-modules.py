#!/usr/bin/env python3
"""Checks the workspace's source layout, as `make check` runs it.

1. No module circle inside any crate. Every `src/` file is a module; a module depends on another
   when it names it (`crate::a::b`, `super::x`, `self::x`, or a child or sibling path after a
   `use`), in code or in `use` lists. Test-only modules (`#[cfg(test)] mod ... { }`) are left out:
   tests may look anywhere. A circle is printed with the line that closes each edge.
2. No `CARGO_MANIFEST_DIR` in a library's or binary's sources (only build scripts and tests may
   use it): a binary that finds its files through the directory it was built in works only
   there.

Exits 1 with what it found, 0 when the tree is clean.
"""

import os
import re
import sys

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def crates():
    """Every workspace member with a src/ directory: (name, src dir)."""
    out = []
    for entry in sorted(os.listdir(ROOT)):
        src = os.path.join(ROOT, entry, "src")
        if os.path.isfile(os.path.join(ROOT, entry, "Cargo.toml")) and os.path.isdir(src):
            out.append((entry, src))
    return out


def module_files(src):
    """Module path (tuple) → file, for every .rs file under src."""
    mods = {}
    for dirpath, _, files in os.walk(src):
        for f in files:
            if not f.endswith(".rs"):
                continue
            full = os.path.join(dirpath, f)
            rel = os.path.relpath(full, src)[:-3].split(os.sep)
            if rel in (["lib"], ["main"]):
                path = ()
            elif rel[-1] == "mod":
                path = tuple(rel[:-1])
            else:
                path = tuple(rel)
            if rel == ["main"] and os.path.isfile(os.path.join(src, "lib.rs")):
                continue  # a binary over the library: it names the library by its crate name
            mods[path] = full
    return mods


def strip_comments_and_strings(text):
    """Blanks out comments and string/char literals (keeping newlines, so line numbers hold)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', text[i:i + 10]) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'r(#*)"', text[i:])
            end = '"' + m.group(1)
            j = text.find(end, i + len(m.group(0)))
            j = n if j < 0 else j + len(end)
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            j += 1
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c == "'":
            # A char literal ('a', '\n', '\u{..}') or a lifetime ('a): only the former is blanked.
            m = re.match(r"'(\\.|\\u\{[0-9a-fA-F]+\}|[^\\'])'", text[i:])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def strip_test_modules(text):
    """Blanks `#[cfg(test)] mod name { ... }` blocks (keeping newlines)."""
    pattern = re.compile(r"#\[cfg\(test\)\]\s*(pub(\([^)]*\))?\s+)?mod\s+" + IDENT + r"\s*\{")
    while True:
        m = pattern.search(text)
        if not m:
            return text
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        text = text[: m.start()] + "".join(ch if ch == "\n" else " " for ch in text[m.start():j]) + text[j:]


def expand_use(tree):
    """`a::{b, c::{d, e}}` → [[a, b], [a, c, d], [a, c, e]] (aliases and globs dropped)."""
    tree = re.sub(r"\s+", "", tree)

    def parse(s, i):
        # Returns (list of paths, index after this tree).
        prefix = []
        while True:
            if i < len(s) and s[i] == "{":
                paths, i = [], i + 1
                while i < len(s) and s[i] != "}":
                    sub, i = parse(s, i)
                    paths.extend(sub)
                    if i < len(s) and s[i] == ",":
                        i += 1
                return [prefix + p for p in paths] or [prefix], i + 1
            m = re.match(IDENT + r"|\*", s[i:])
            if not m:
                return [prefix], i
            prefix.append(m.group(0))
            i += len(m.group(0))
            if s.startswith("as", i) and not s.startswith("::", i):
                m2 = re.match(r"as" + IDENT, s[i:])
                if m2:
                    i += len(m2.group(0))
            if s.startswith("::", i):
                i += 2
                continue
            return [[x for x in prefix if x != "*"]], i

    paths, _ = parse(tree, 0)
    return paths


def resolve(current, path, mods):
    """(module, rest of the path) a path names from module `current`, or None (another crate,
    std, a local)."""
    if not path:
        return None
    head = path[0]
    if head == "crate":
        base, rest = (), path[1:]
    elif head in ("super", "self"):
        base, rest = tuple(current), path
        while rest and rest[0] in ("super", "self"):
            if rest[0] == "super":
                base = base[:-1]
            rest = rest[1:]
    elif tuple(current) + (head,) in mods:
        base, rest = tuple(current), path
    else:
        return None
    target = tuple(base)
    i = 0
    while i < len(rest) and target + (rest[i],) in mods:
        target = target + (rest[i],)
        i += 1
    return target, rest[i:]


def reexports(mod, mods, cache):
    """Item name → path, for the `pub use` items of module `mod` (a re-export is not a
    dependency on the module that re-exports it)."""
    if mod not in cache:
        cache[mod] = {}
        with open(mods[mod], encoding="utf-8") as f:
            text = strip_test_modules(strip_comments_and_strings(f.read()))
        for m in re.finditer(r"\bpub(\([^)]*\))?\s+use\s+([^;]+);", text):
            for p in expand_use(m.group(2)):
                if p:
                    cache[mod][p[-1]] = p
    return cache[mod]


def edges_of(current, text, mods, cache):
    """(target module, line number) for every path in `text` that names another module."""
    current = tuple(current)
    found = []
    line_of = lambda pos: text.count("\n", 0, pos) + 1

    def add(path, pos, depth=0):
        r = resolve(current if depth == 0 else path[1], path if depth == 0 else path[0], mods)
        if r is None:
            return
        target, rest = r
        if target == current:
            return
        if current[: len(target)] == target:
            # An ancestor: only what it defines itself counts, not what it re-exports.
            if not rest:
                return
            again = reexports(target, mods, cache).get(rest[0])
            if again is not None and depth < 8:
                add((again + list(rest[1:]), target), pos, depth + 1)
                return
        found.append((target, line_of(pos)))

    for m in re.finditer(r"\b(pub(\([^)]*\))?\s+)?use\s+([^;]+);", text):
        if m.group(1) and m.group(2) is None:
            continue  # `pub use`: a re-export forwards a name, it is not the module's dependency
        for p in expand_use(m.group(3)):
            add(p, m.start())
    body = re.sub(r"\buse\s+[^;]+;", lambda m: "".join(ch if ch == "\n" else " " for ch in m.group(0)), text)
    for m in re.finditer(r"(?<![A-Za-z0-9_:])((?:" + IDENT + r"::)+" + IDENT + ")", body):
        add(m.group(1).split("::"), m.start())
    return found


def cycles(graph):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def name(crate, mod):
    return crate + ("::" + "::".join(mod) if mod else "")


def main():
    problems = []
    for crate, src in crates():
        mods = module_files(src)
        graph, cache = {}, {}
        for mod, path in sorted(mods.items()):
            with open(path, encoding="utf-8") as f:
                raw = f.read()
            text = strip_test_modules(strip_comments_and_strings(raw))
            code = strip_test_modules(re.sub(r"//[^\n]*", "", raw))
            if "CARGO_MANIFEST_DIR" in code:
                line = code[: code.index("CARGO_MANIFEST_DIR")].count("\n") + 1
                problems.append(
                    f"{os.path.relpath(path, ROOT)}:{line}: CARGO_MANIFEST_DIR in a crate's sources: an installed "
                    "binary has no source tree; embed the file (include_bytes!) or take a flag"
                )
            for target, line in edges_of(mod, text, mods, cache):
                # A child naming its ancestor's module root (`crate::` for lib.rs items) is an
                # edge to that ancestor.
                graph.setdefault(mod, {}).setdefault(target, (os.path.relpath(path, ROOT), line))
        for comp in cycles(graph):
            members = set(comp)
            lines = []
            for v in comp:
                for w, (file, line) in sorted(graph.get(v, {}).items()):
                    if w in members:
                        lines.append(f"    {name(crate, v)} -> {name(crate, w)}  ({file}:{line})")
            problems.append(f"module circle in `{crate}`: " + ", ".join(name(crate, v) for v in comp) + "\n" + "\n".join(lines))
    if problems:
        print("\n".join(problems), file=sys.stderr)
        print(f"check-modules: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print("check-modules: no module circle, no CARGO_MANIFEST_DIR in crate sources")
    return 0


if __name__ == "__main__":
    sys.exit(main())
