#!/usr/bin/env python3
"""Lists the circles between the files of each crate: file A uses something of file B (a `use`
line or a `crate::`/`super::` path in code) and B, directly or through others, uses A. Each
circle is printed as its files, with one use line of each arrow, so that the shared piece can
be moved below both. Exits 1 if there is any circle.

Usage: python3 scripts/module-cycles.py [CRATE_DIR ...]   (default: every crate of the workspace)

Reads `src/` of each crate: a file's module path comes from its place (`a/b.rs` and `a/b/mod.rs`
are `crate::a::b`); a path `crate::a::b::C` is an arrow to the deepest file that exists on it,
`super::x` and `self::x` are resolved from the file's module. Re-exports are followed: a path
that names an item a `mod.rs` re-exports with `pub use` leads to the file that defines it (so
going through `crate::` re-exports does not hide the direction). Arrows from a `mod.rs` to its
own children (declaring and re-exporting them) are not counted.
"""
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
USE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", re.M)
PATH = re.compile(r"\b((?:crate|super|self)(?:::[A-Za-z_][A-Za-z0-9_]*)+)")


def module_of(src, path):
    rel = os.path.relpath(path, src)[:-3].split(os.sep)
    if rel[-1] in ("mod", "lib", "main"):
        rel = rel[:-1]
    return tuple(rel)


def expand_use(tree):
    """`a::{b, c::{d}}` -> ['a::b', 'a::c::d'] (aliases and globs kept as their path)."""
    tree = re.sub(r"\s+", "", tree)
    depth, out = 0, []
    i = tree.find("{")
    if i < 0:
        return [tree.split(" as ")[0].rstrip(":*").rstrip(":")]
    prefix = tree[:i].rstrip(":")
    body = tree[i + 1:tree.rindex("}")]
    parts, buf = [], ""
    for ch in body:
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(buf)
            buf = ""
        else:
            buf += ch
    if buf:
        parts.append(buf)
    for p in parts:
        for sub in expand_use(p):
            if sub in ("self", ""):
                out.append(prefix)
            else:
                out.append(prefix + "::" + sub)
    return out


def strip_comments(text):
    text = re.sub(r"//[^\n]*", "", text)
    return re.sub(r"/\*.*?\*/", "", text, flags=re.S)


def crate_graph(crate_dir):
    src = os.path.join(crate_dir, "src")
    files = {}
    for d, _, names in os.walk(src):
        for n in names:
            if n.endswith(".rs"):
                p = os.path.join(d, n)
                files[module_of(src, p)] = p
    texts = {m: strip_comments(open(p, encoding="utf-8").read()) for m, p in files.items()}
    # re-exports of each module: item name -> the module path it comes from
    reexports = {}
    for m, t in texts.items():
        for u in USE.finditer(t):
            line = t[u.start():u.end()]
            if not re.match(r"^\s*pub(\([^)]*\))?\s+use", line):
                continue
            for path in expand_use(u.group(1)):
                target = resolve_prefix(m, path.split("::"), files)
                if target is not None:
                    name = path.split("::")[-1].split(" as ")[-1]
                    reexports.setdefault(m, {})[name] = target

    def target_of(m, path):
        seg = path.split("::")
        t = resolve_prefix(m, seg, files)
        if t is None:
            return None
        # follow a re-export: crate::a::Item where a re-exports Item from a::b
        full = absolute(m, seg)
        rest = full[len(t):]
        seen = set()
        while rest and t in reexports and rest[0] in reexports[t] and t not in seen:
            seen.add(t)
            t2 = reexports[t][rest[0]]
            if t2 == t:
                break
            t = t2
            rest = rest[1:]
        return t

    edges = {}
    for m, t in texts.items():
        paths = [p for u in USE.finditer(t) for p in expand_use(u.group(1))]
        paths += PATH.findall(t)
        for p in paths:
            if not p.startswith(("crate", "super", "self")):
                continue
            tgt = target_of(m, p)
            if tgt is None or tgt == m:
                continue
            # a parent module declaring or re-exporting its children is not an arrow
            if tgt[: len(m)] == m and files[m].endswith(("mod.rs", "lib.rs", "main.rs")):
                continue
            edges.setdefault(m, {}).setdefault(tgt, p)
    return files, edges


def absolute(m, seg):
    if seg[0] == "crate":
        return tuple(seg[1:])
    base = list(m)
    i = 0
    while i < len(seg) and seg[i] in ("super", "self"):
        if seg[i] == "super":
            base = base[:-1]
        i += 1
    return tuple(base + seg[i:])


def resolve_prefix(m, seg, files):
    full = absolute(m, seg)
    for n in range(len(full), -1, -1):
        if full[:n] in files:
            return full[:n]
    return None


def cycles(edges):
    """Strongly connected components of more than one file (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, {}):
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
    for v in list(edges):
        if v not in index:
            visit(v)
    return out


def name(files, m):
    return os.path.relpath(files[m], ROOT)


def main():
    crates = sys.argv[1:] or [os.path.join(ROOT, d) for d in
                              [".", "crates/sim", "crates/panorama", "crates/memory", "crates/agent", "python"]]
    total = 0
    for c in crates:
        files, edges = crate_graph(c)
        for comp in cycles(edges):
            total += 1
            print(f"circle ({len(comp)} files):")
            members = set(comp)
            for a in comp:
                for b, via in sorted(edges.get(a, {}).items()):
                    if b in members:
                        print(f"  {name(files, a)} -> {name(files, b)}   ({via})")
    print(f"{total} circle(s)")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
