#!/usr/bin/env python3
"""The module graph of every crate in the workspace, and its cycles.

For each lib and bin target of each workspace package (`cargo metadata --no-deps`) it reads
the module tree from the `mod NAME;` declarations (from the crate root down; `#[cfg(test)]`
modules and items are left out), and in each module the paths it names: `use crate::...`
trees, `crate::x::...` and `super::...` paths in code and in doc comments (an intra-doc link
is resolved by rustdoc, so it is a dependency too; plain `//` comments are not). A path is an
edge to the longest module it names; a name the module re-exports with `pub use` is followed
to where it comes from, so `crate::RosNode` is an edge to `dds`, not to the crate root. The
crate root's own `mod` and `pub use` lines are its facade, not edges.

Prints `crate: module -> dependencies` per module, then each cycle; exit status 1 if there
is any. Usage: tools/modgraph.py [--quiet] [PACKAGE ...] (default: every package).
"""

import json
import os
import re
import subprocess
import sys


def strip_comments(text):
    """Drops `//` comments that are not doc comments (`///`, `//!`)."""
    out = []
    for line in text.split("\n"):
        m = re.search(r"//", line)
        if m and not re.match(r"\s*//[/!]", line):
            # Only a comment start outside a string literal (a rough count of quotes).
            i = m.start()
            if line[:i].count('"') % 2 == 0:
                line = line[:i]
        out.append(line)
    # Block comments are left: `/**` in doc text (a parameter file's `/**` key) is no comment.
    return "\n".join(out)


def strip_cfg_test(text):
    """Removes each item under `#[cfg(test)]`: a `mod x { ... }`, a `mod x;`, a `use ...;` or
    any other item up to its matching `}` or `;`."""
    while True:
        m = re.search(r"#\[cfg\(test\)\]", text)
        if not m:
            return text
        i, depth = m.end(), 0
        while i < len(text):
            c = text[i]
            if c == "{":
                depth += 1
            elif c == "}":
                depth -= 1
                if depth == 0:
                    i += 1
                    break
            elif c == ";" and depth == 0:
                i += 1
                break
            i += 1
        text = text[: m.start()] + text[i:]


def expand_use(tree):
    """`a::{b, c::{d, e}}` -> ['a::b', 'a::c::d', 'a::c::e'] (aliases dropped)."""
    tree = re.sub(r"\s+as\s+\w+", "", tree)
    tree = re.sub(r"\s+", "", tree)
    depth, parts = 0, []
    i = tree.find("{")
    if i < 0:
        return [tree]
    prefix, body = tree[:i], tree[i + 1 : tree.rfind("}")]
    start = 0
    for j, c in enumerate(body):
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(body[start:j])
            start = j + 1
    parts.append(body[start:])
    out = []
    for p in parts:
        if p:
            out.extend(prefix + q for q in expand_use(p))
    return out


USE = re.compile(r"\b(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);")
PATH = re.compile(r"(?<![\w:$])((?:crate|super|self)(?:::(?:super|\w+))+)")
MOD = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;", re.M)


class Crate:
    def __init__(self, name, root):
        self.name = name
        self.files = {}  # module path -> source text (test items stripped)
        self.reexports = {}  # module path -> {name: absolute path}
        self.load("crate", root, is_dir_owner=True)

    def load(self, module, path, is_dir_owner):
        with open(path, encoding="utf-8") as f:
            text = strip_cfg_test(strip_comments(f.read()))
        self.files[module] = text
        base = os.path.dirname(path)
        if not is_dir_owner:
            base = os.path.join(base, os.path.splitext(os.path.basename(path))[0])
        for name in MOD.findall(text):
            for cand, owner in ((f"{base}/{name}.rs", False), (f"{base}/{name}/mod.rs", True)):
                if os.path.exists(cand):
                    self.load(f"{module}::{name}", cand, owner)
                    break

    def absolute(self, module, path):
        """A path as seen from `module`, made absolute (`crate::...`); None if external."""
        segs = path.split("::")
        if segs[0] == "crate":
            return path
        if segs[0] not in ("self", "super"):
            # A `use` of a sibling module by its bare name (2018 uniform paths).
            child = f"{module}::{segs[0]}"
            return "::".join([child] + segs[1:]) if child in self.files else None
        cur = module.split("::")
        while segs and segs[0] in ("self", "super"):
            if segs.pop(0) == "super":
                cur = cur[:-1]
        return "::".join(cur + segs) if cur else None

    def uses(self, module):
        """(path, is_pub) of every use tree leaf and every inline path in `module`."""
        text = self.files[module]
        out = []
        for m in USE.finditer(text):
            for leaf in expand_use(m.group(2)):
                out.append((leaf, bool(m.group(1))))
        code = USE.sub("", text)
        out.extend((p, False) for p in PATH.findall(code))
        return out

    def module_of(self, path, seen=()):
        """The module an absolute path ends in, re-exports followed."""
        segs = path.split("::")
        for n in range(len(segs), 0, -1):
            mod = "::".join(segs[:n])
            if mod in self.files:
                rest = segs[n:]
                target = self.reexports.get(mod, {}).get(rest[0]) if rest else None
                if target and target not in seen:
                    return self.module_of(target + "::".join([""] + rest[1:]), seen + (target,))
                return mod
        return None

    def graph(self):
        for mod in self.files:
            r = {}
            for path, is_pub in self.uses(mod):
                a = self.absolute(mod, path)
                if a and is_pub:
                    last = path.split("::")[-1]
                    if last not in ("self", "*"):
                        r[last] = a
            self.reexports[mod] = r
        edges = {}
        for mod in self.files:
            deps = set()
            for path, is_pub in self.uses(mod):
                if mod == "crate" and is_pub:
                    continue  # the facade
                a = self.absolute(mod, path)
                if not a:
                    continue
                target = self.module_of(a)
                # A module's own children are part of it; a path into itself is no edge.
                if target and target != mod and not target.startswith(mod + "::"):
                    deps.add(target)
            edges[mod] = sorted(deps)
        return edges


def cycles(edges):
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, []):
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

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def one_cycle(edges, comp, start=None):
    """A shortest cycle through `start` (default: the first module of `comp`), as
    `a -> b -> a`."""
    start = start or comp[0]
    prev, queue = {start: None}, [start]
    while queue:
        v = queue.pop(0)
        for w in edges.get(v, []):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return " -> ".join(reversed(path)) + f" -> {start}"
            if w in comp and w not in prev:
                prev[w] = v
                queue.append(w)
    return ""


def main(argv):
    quiet = "--quiet" in argv
    wanted = [a for a in argv if not a.startswith("--")]
    meta = json.loads(
        subprocess.check_output(["cargo", "metadata", "--no-deps", "--format-version", "1"])
    )
    found = False
    for pkg in sorted(meta["packages"], key=lambda p: p["name"]):
        if wanted and pkg["name"] not in wanted:
            continue
        for target in pkg["targets"]:
            if not {"lib", "bin", "proc-macro"} & set(target["kind"]):
                continue
            name = pkg["name"] if "bin" not in target["kind"] else f"{pkg['name']} (bin {target['name']})"
            crate = Crate(name, target["src_path"])
            edges = crate.graph()
            if len(edges) == 1 and not edges["crate"]:
                continue  # a one-file crate
            if not quiet:
                print(f"{name}:")
                for mod, deps in sorted(edges.items()):
                    short = lambda m: m.removeprefix("crate::") if m != "crate" else "(root)"
                    print(f"  {short(mod)} -> {', '.join(short(d) for d in deps) or '-'}")
            for comp in cycles(edges):
                found = True
                print(f"{name}: CYCLE among {', '.join(c.removeprefix('crate::') for c in comp)}:")
                # The shortest cycle through each of its modules, each cycle once.
                seen = set()
                for start in comp:
                    cyc = one_cycle(edges, comp, start)
                    key = frozenset(cyc.split(" -> "))
                    if key not in seen:
                        seen.add(key)
                        print(f"  {cyc.replace('crate::', '')}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
