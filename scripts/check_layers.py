#!/usr/bin/env python3
"""No module imports a layer at or above its own: the layer order of ARCHITECTURE.md, checked.

ARCHITECTURE.md holds a fenced ```layers block, one line per library crate:

    runtime/src: messages | dataset encode | policy | pipeline | io | control | config

from the bottom layer up; modules in one layer may not import each other. Every top-level
module of the crate (a file or folder of src/) must be placed, except the modules only the
binary declares (`mod x;` in main.rs), which sit above everything. Items defined in the crate
root (its one error type) may be used from anywhere. References are `crate::<module>` paths
anywhere in the code (uses and inline paths, grouped `crate::{a, b::c}` included, and names the
root re-exports counted as their module's), outside
comments and outside the trailing `#[cfg(test)] mod` of each file.

    scripts/check_layers.py            # exit 1 and one line per upward import
    scripts/check_layers.py --graph    # also print each module's imports
"""
import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def layers_from_architecture():
    text = (ROOT / "ARCHITECTURE.md").read_text()
    m = re.search(r"```layers\n(.*?)```", text, re.S)
    if not m:
        sys.exit("ARCHITECTURE.md has no ```layers block")
    crates = {}
    for line in m.group(1).strip().splitlines():
        src, _, order = line.partition(":")
        crates[src.strip()] = [layer.split() for layer in order.split("|")]
    return crates


def code_of(path):
    text = path.read_text()
    cut = re.search(r"^#\[cfg\(test\)\]\s*\n\s*(pub(\(crate\))? )?mod \w+", text, re.M)
    if cut:
        text = text[: cut.start()]
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return "\n".join(line.split("//", 1)[0] for line in text.splitlines())


def top_level_refs(code):
    refs = set(re.findall(r"\bcrate::(\w+)", code))
    for m in re.finditer(r"\bcrate::\{", code):
        depth, i, item, items = 1, m.end(), "", []
        while i < len(code) and depth:
            c = code[i]
            if c == "{":
                depth += 1
            elif c == "}":
                depth -= 1
            if depth == 1 and c == ",":
                items.append(item)
                item = ""
            elif depth >= 1:
                item += c
            i += 1
        items.append(item)
        for it in items:
            name = re.match(r"\s*(\w+)", it)
            if name:
                refs.add(name.group(1))
    refs.discard("self")
    return refs


def root_items(src):
    lib = (src / "lib.rs").read_text()
    return set(re.findall(r"^pub (?:enum|struct|fn|type|const|trait|static) (\w+)", lib, re.M))


def reexports(src):
    """Names the crate root re-exports (`pub use module::{A, B};`), mapped to their module."""
    lib = (src / "lib.rs").read_text()
    names = {}
    for m in re.finditer(r"^pub use (\w+)::(\{[^}]*\}|\w+);", lib, re.M):
        for name in re.findall(r"\w+", m.group(2)):
            names[name] = m.group(1)
    return names


def binary_modules(src):
    main = src / "main.rs"
    return set(re.findall(r"^\s*(?:pub )?mod (\w+);", main.read_text(), re.M)) if main.exists() else set()


def check(src_dir, order, graph):
    src = ROOT / src_dir
    rank = {m: i for i, layer in enumerate(order) for m in layer}
    roots, binary, via_root = root_items(src), binary_modules(src), reexports(src)
    problems, edges = [], {}
    modules = sorted(
        {p.stem for p in src.glob("*.rs") if p.stem not in ("lib", "main")} | {p.name for p in src.iterdir() if p.is_dir()}
    )
    for mod in modules:
        if mod in binary:
            continue
        if mod not in rank:
            problems.append(f"{src_dir}/{mod}: not placed in a layer (ARCHITECTURE.md, ```layers)")
            continue
        files = [src / f"{mod}.rs"] if (src / f"{mod}.rs").exists() else []
        if (src / mod).is_dir():
            files += sorted((src / mod).rglob("*.rs"))
        for f in files:
            for target in sorted({via_root.get(r, r) for r in top_level_refs(code_of(f))}):
                if target == mod or target in roots:
                    continue
                edges.setdefault(mod, set()).add(target)
                if target in binary:
                    problems.append(f"{f.relative_to(ROOT)}: imports the binary's module `{target}`")
                elif target not in rank:
                    continue  # a name that is not a module (a macro's path, say)
                elif rank[target] >= rank[mod]:
                    where = "its own layer" if rank[target] == rank[mod] else "a layer above"
                    problems.append(f"{f.relative_to(ROOT)}: `{mod}` imports `{target}`, {where}")
    if graph:
        for mod in modules:
            print(f"{src_dir}: {mod} -> {', '.join(sorted(edges.get(mod, ()))) or '-'}")
    return problems, len(modules)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--graph", action="store_true")
    args = p.parse_args()
    problems, count = [], 0
    for src_dir, order in layers_from_architecture().items():
        pr, n = check(src_dir, order, args.graph)
        problems += pr
        count += n
    for line in problems:
        print(line)
    if problems:
        sys.exit(f"{len(problems)} import(s) against the layer order")
    print(f"layers: {count} modules in {len(layers_from_architecture())} crates, no upward import")


if __name__ == "__main__":
    main()
