"""The board image as `emulate.py` and `size.sh` read it: a 32-bit little-endian ELF's segments,
sections and symbols, and Rust symbol names made readable. Python's standard library only."""

import re
import struct

SHT_SYMTAB, SHT_NOBITS = 2, 8
SHF_WRITE, SHF_ALLOC = 1, 2
STT_FUNC = 2


def cstr(data, at):
    """The NUL-terminated string at `at` in `data`."""
    return data[at:data.index(b"\0", at)].decode(errors="replace")


class Elf:
    """`segments`: (type, offset, vaddr, paddr, filesz) of each program header; `sections`: a
    dict per section header (name, type, flags, addr, off, size, link, entsize); `contents`:
    the bytes of every section that has them, by name; `symbols`: name → (value, size, type);
    `functions`: (start, end, name) of every sized function symbol, Thumb bit cleared."""

    def __init__(self, path):
        data = self.data = path.read_bytes()
        if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
            raise ValueError(f"{path}: not a 32-bit little-endian ELF")
        phoff, shoff = struct.unpack_from("<II", data, 0x1C)
        phentsize, phnum, shentsize, shnum, shstrndx = struct.unpack_from("<HHHHH", data, 0x2A)
        self.segments = [struct.unpack_from("<5I", data, phoff + i * phentsize)
                         for i in range(phnum)]
        raw = [struct.unpack_from("<10I", data, shoff + i * shentsize) for i in range(shnum)]
        names = raw[shstrndx][4]
        self.sections = [dict(name=cstr(data, names + s[0]), type=s[1], flags=s[2], addr=s[3],
                              off=s[4], size=s[5], link=s[6], entsize=s[9]) for s in raw]
        self.contents = {s["name"]: data[s["off"]:s["off"] + s["size"]]
                         for s in self.sections if s["type"] != SHT_NOBITS}
        self.symbols, self.functions = {}, []
        for sec in self.sections:
            if sec["type"] != SHT_SYMTAB:
                continue
            strtab = self.sections[sec["link"]]["off"]
            for k in range(sec["size"] // sec["entsize"]):
                name, value, size, info = struct.unpack_from(
                    "<IIIB", data, sec["off"] + k * sec["entsize"])
                if name:
                    name = cstr(data, strtab + name)
                    self.symbols[name] = (value, size, info & 0xF)
                    if info & 0xF == STT_FUNC and size:
                        self.functions.append((value & ~1, (value & ~1) + size, name))


def demangle(sym):
    """The path of a legacy (`_ZN…E`) or v0 (`_R…`) Rust symbol, without generic arguments and
    hash, e.g. `tandem_core::filter::Filter::step`; other names unchanged."""
    if sym.startswith("_ZN") and sym.endswith("E"):
        parts, i = [], 3
        while i < len(sym) - 1 and sym[i].isdigit():
            j = i
            while sym[j].isdigit():
                j += 1
            parts.append(sym[j:j + int(sym[i:j])])
            i = j + int(sym[i:j])
        if parts and re.fullmatch(r"h[0-9a-f]{16}", parts[-1]):
            parts.pop()
        path = "::".join(p[1:] if p.startswith("_$") else p for p in parts)
        for escape, char in (("$LT$", "<"), ("$GT$", ">"), ("$C$", ","), ("$u7b$", "{"),
                             ("$u7d$", "}"), ("$u20$", " "), ("$RF$", "&"), ("$BP$", "*"),
                             ("$LP$", "("), ("$RP$", ")"), ("$SP$", "@"), ("..", "::")):
            path = path.replace(escape, char)
    elif sym.startswith("_R"):
        body, parts, i = re.sub(r"Cs[0-9A-Za-z]+_", "C", sym[2:]), [], 0
        while i < len(body):
            if not body[i].isdigit():
                i += 1
                continue
            j = i
            while j < len(body) and body[j].isdigit():
                j += 1
            n = int(body[i:j])
            j += body[j:j + 1] == "_"
            parts.append(body[j:j + n])
            i = j + n
        path = "::".join(parts) or sym
    else:
        return sym
    while True:  # drop `<…>`, innermost first
        shorter = re.sub(r"<[^<>]*>", "", path)
        if shorter == path:
            return path
        path = shorter
