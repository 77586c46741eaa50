"""What the pickle inside a torch.save file names, read with pickletools (nothing is loaded)."""

import io
import pickletools
import zipfile


def pickled_globals(data: bytes) -> set[str]:
    """module.name of every class or function the pickle inside a torch.save file names.
    STACK_GLOBAL takes both from the stack: the last two strings pushed, literally or from
    the memo (a module named twice is fetched from the memo the second time)."""
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        pickle_bytes = archive.read(next(n for n in archive.namelist() if n.endswith("data.pkl")))
    names, strings, memo, last = set(), [], {}, None
    for opcode, arg, _ in pickletools.genops(pickle_bytes):
        if opcode.name == "GLOBAL":
            names.add(arg.replace(" ", "."))
        elif opcode.name == "STACK_GLOBAL":
            names.add(".".join(strings[-2:]))
        elif opcode.name == "MEMOIZE":
            memo[len(memo)] = last
        elif opcode.name in ("PUT", "BINPUT", "LONG_BINPUT"):
            memo[arg] = last
        elif opcode.name in ("GET", "BINGET", "LONG_BINGET"):
            last = memo.get(arg)
            if isinstance(last, str):
                strings.append(last)
        else:
            last = arg if isinstance(arg, str) else None
            if isinstance(arg, str):
                strings.append(arg)
    return names
