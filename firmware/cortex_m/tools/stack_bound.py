#!/usr/bin/env python3
"""Static worst-case stack bound from GCC's -fcallgraph-info=su files (.ci, VCG format).

  stack_bound.py ROOT file.ci [file.ci ...] [--elf image.elf --objdump arm-none-eabi-objdump]

Nodes carry each function's frame ("N bytes (static)"; "dynamic" frames make the bound
invalid and are reported); edges are the direct calls. The bound is the deepest path from
ROOT (e.g. main, Reset_Handler). Functions without a node (libgcc/newlib: __aeabi_uldivmod,
memcpy, soft-float) have no .ci: with --elf their frames are read from the disassembly
(push / vpush / sub sp prologue, and their own bl calls), else they count as 0 and are listed. Recursion or calls through pointers (not in the graph) are reported.
Prints "stack_bound_bytes N" and the path.
"""
import re
import sys
from functools import lru_cache


def key(title):
    # "file.cpp:mangled" -> "mangled" so calls across translation units meet.
    name = title.rsplit(":", 1)[-1] if ":" in title else title
    return name.lstrip("*")  # "*main": an asm label (startup.cpp calls main by its asm name)


def disassembly_frames(elf, objdump):
    """Frames and direct calls of every function in elf, from its prologue."""
    import subprocess
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", elf], check=True,
                          capture_output=True, text=True).stdout
    frames, calls, name = {}, {}, None
    for line in text.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            name = m.group(1)
            frames[name], calls[name] = 0, set()
            continue
        if name is None:
            continue
        ins = line.split("\t")
        if len(ins) < 3:
            continue
        op, args = ins[1].strip(), ins[2].strip()
        if op.startswith("push") or op.startswith("stmdb") and args.startswith("sp!"):
            frames[name] += 4 * len(re.findall(r"r\d+|lr|ip|fp|sl|sb", args.split("{")[-1]))
        elif op.startswith("vpush"):
            frames[name] += 8 * len(re.findall(r"d\d+", args)) + 4 * len(re.findall(r"s\d+", args))
        elif op.startswith("sub") and args.startswith("sp, sp, #") or op.startswith("sub") and args.startswith("sp, #"):
            frames[name] += int(args.split("#")[-1], 0)
        pre = re.search(r"\[sp, #-(\d+)\]!", args)  # str/strd with pre-decrement of sp
        if pre and op.startswith("str"):
            frames[name] += int(pre.group(1))
        bl = re.search(r"<([^>+]+)>", args) if op in ("bl", "blx", "b.w", "b") else None
        if bl and bl.group(1) != name:
            calls[name].add(bl.group(1))
    return frames, calls


def main():
    args = sys.argv[1:]
    elf = objdump = None
    if "--elf" in args:
        i = args.index("--elf"); elf = args[i + 1]; del args[i:i + 2]
    if "--objdump" in args:
        i = args.index("--objdump"); objdump = args[i + 1]; del args[i:i + 2]
    root, files = args[0], args[1:]
    frame, dynamic, calls, indirect, no_info = {}, set(), {}, set(), set()
    has_info = set()
    node_re = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
    edge_re = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
    for f in files:
        text = open(f, encoding="utf-8", errors="replace").read()
        for m in node_re.finditer(text):
            k = key(m.group(1))
            su = re.search(r"(\d+) bytes \(([^)]*)\)", m.group(2))
            if su:
                frame[k] = max(frame.get(k, 0), int(su.group(1)))
                has_info.add(k)
                if "dynamic" in su.group(2):
                    dynamic.add(k)
            else:
                frame.setdefault(k, 0)  # an external function: no frame info in this file
                no_info.add(k)
        for m in edge_re.finditer(text):
            src, dst = key(m.group(1)), key(m.group(2))
            if dst == "__indirect_call":
                indirect.add(src)
                continue
            calls.setdefault(src, set()).add(dst)
    # newlib's __libc_init_array calls the static constructors through a pointer table.
    ctors = {k for k in frame if k.startswith("_GLOBAL__sub_I_")}
    if ctors:
        calls.setdefault("__libc_init_array", set()).update(ctors)
        frame.setdefault("__libc_init_array", 0)
    if root not in frame:
        sys.exit(f"stack_bound: {root} not found in the call graph")
    if elf:
        dis_frames, dis_calls = disassembly_frames(elf, objdump or "arm-none-eabi-objdump")
        for f, size in dis_frames.items():
            if f not in has_info:
                frame[f] = size
                calls.setdefault(f, set()).update(c for c in dis_calls[f] if c in dis_frames)
    unknown, recursive = set(), set()
    sys.setrecursionlimit(10000)

    @lru_cache(maxsize=None)
    def depth(fn, stack=()):
        if fn in stack:
            recursive.add(fn)
            return 0, (fn + " (recursion)",)
        if fn not in frame:
            # Complete-object constructors/destructors (C1/D1) are aliases of the base-object
            # ones (C2/D2) that GCC emits: follow the alias.
            alias = re.sub(r"C1E", "C2E", re.sub(r"D1E", "D2E", fn))
            if alias != fn and alias in frame:
                return depth(alias, stack)
            unknown.add(fn)
            return 0, (fn + " (no frame info: 0)",)
        best, best_path = 0, ()
        for callee in sorted(calls.get(fn, ())):
            d, p = depth(callee, stack + (fn,))
            if d > best:
                best, best_path = d, p
        return frame[fn] + best, (f"{fn} ({frame[fn]})",) + best_path

    bound, path = depth(root)
    print(f"stack_bound_bytes {bound}")
    print("stack_bound_path " + " -> ".join(path))
    if unknown:
        print("stack_bound_zero_frame_leaves " + " ".join(sorted(unknown)))
    if dynamic:
        print("stack_bound_dynamic_frames " + " ".join(sorted(dynamic)))
    if recursive:
        print("stack_bound_recursion " + " ".join(sorted(recursive)))
    if indirect:
        print("stack_bound_indirect_calls_from " + " ".join(sorted(indirect)))


if __name__ == "__main__":
    main()
