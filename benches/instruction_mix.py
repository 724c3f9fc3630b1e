#!/usr/bin/env python3
"""The instruction mix of the engine's passes, per bond update.

    instruction_mix.py CALLGRIND_OUT BINARY UPDATES

CALLGRIND_OUT is a callgrind profile taken with --dump-instr=yes (one cost
per instruction address), BINARY the pericell binary it ran, UPDATES the
bond updates of the run (bonds × steps, summed over the bench's cases).
For each pass it sums the executed instructions by address, reads their
mnemonics with objdump, and prints them by class: what the pass spends on
arithmetic and what on moving data and control. Called by
benches/instructions.sh when MIX=1.
"""
import collections
import re
import subprocess
import sys

PASSES = {"bond pass": "bond_chunk", "particle pass": "particle_chunk"}

# Classes in print order: (name, test on mnemonic and operands).
CLASSES = [
    ("arithmetic: add, sub, mul", lambda op, a: re.match(r"v?(add|sub|mul)[ps]d$", op)),
    ("arithmetic: div, sqrt", lambda op, a: re.match(r"v?(div|sqrt)[ps]d$", op)),
    ("compare, mask, max, select", lambda op, a: re.match(
        r"v?(max|min|cmp\w*[ps]d|u?comisd|and|andn|or|xor|blendv|test|movmsk|kmov|kor|kand|ktest|kortest)", op)),
    ("shuffle, insert, broadcast, convert", lambda op, a: re.match(
        r"v(unpck|perm|shuf|insert|extract|broadcast|blend|movddup|movhp|movlp|movlh|movhl|pshuf|palign|pbroadcast|pinsr|pextr|punpck|pmov[sz]x|cvt|expand|compress)", op)),
    # AT&T operand order: a store's destination, the last operand, is memory.
    ("vector load", lambda op, a: op.startswith("v") and "mov" in op and "(" in a and not a.endswith(")")),
    ("vector store", lambda op, a: op.startswith("v") and "mov" in op and a.endswith(")")),
    ("vector register move", lambda op, a: op.startswith("v") and "mov" in op),
    ("scalar load, store, lea", lambda op, a: re.match(r"(mov|lea|push|pop)", op) and "(" in a),
    ("integer, index, loop counter", lambda op, a: re.match(
        r"(add|sub|inc|dec|imul|shl|shr|sar|and|or|xor|neg|not|mov|vp(add|sub|sr|sl|and|or|xor))", op)),
    ("compare and branch", lambda op, a: re.match(r"(j|cmp|test|set|cmov|call|ret)", op)),
]


def costs_by_address(path, key):
    """Executed instructions per address of the functions whose name holds `key`."""
    names, per = {}, collections.Counter()
    function, address, after_calls = "", 0, False
    for line in open(path):
        line = line.rstrip("\n")
        m = re.match(r"^c?fn=\((\d+)\)(?: (.*))?$", line)
        if m:
            if m.group(2):
                names[m.group(1)] = m.group(2)
            if line.startswith("fn="):
                function = names.get(m.group(1), "")
            continue
        if line.startswith("calls="):
            after_calls = True  # the next cost line is a call's inclusive cost
            continue
        parts = line.split()
        if len(parts) < 3 or not re.match(r"^(0x[0-9a-f]+|[+-]\d+|\*)$", parts[0]):
            continue
        if parts[0].startswith("0x"):
            address = int(parts[0], 16)
        elif parts[0] != "*":
            address += int(parts[0], 0)
        if after_calls:
            after_calls = False
        elif key in function:
            per[address] += int(parts[2])
    return per


def mnemonics(binary, addresses):
    """`address → (mnemonic, operands)` from objdump over the addresses' span."""
    out = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", f"--start-address={min(addresses)}",
         f"--stop-address={max(addresses) + 16}", binary],
        capture_output=True, text=True, check=True).stdout
    table = {}
    for line in out.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m:
            table[int(m.group(1), 16)] = (m.group(2), m.group(3))
    return table


def main():
    profile, binary, updates = sys.argv[1], sys.argv[2], int(sys.argv[3])
    for name, key in PASSES.items():
        per = costs_by_address(profile, key)
        if not per:
            print(f"{name}: not found in the profile")
            continue
        table = mnemonics(binary, per)
        by_class, examples = collections.Counter(), collections.defaultdict(collections.Counter)
        for address, count in per.items():
            op, operands = table.get(address, ("?", ""))
            label = next((c for c, test in CLASSES if test(op, operands)), "other")
            by_class[label] += count
            examples[label][op] += count
        total = sum(per.values())
        print(f"{name}: {total / updates:.1f} instructions per bond update")
        for label in [c for c, _ in CLASSES] + ["other"]:
            if by_class[label]:
                top = ", ".join(f"{op} {n / updates:.1f}" for op, n in examples[label].most_common(4))
                print(f"  {label:<36} {by_class[label] / updates:6.1f}  ({top})")


if __name__ == "__main__":
    main()
