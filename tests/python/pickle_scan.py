"""What the pickle inside a torch.save file names, read with pickletools (nothing is loaded)."""

import io
import pickletools
import zipfile


def pickled_globals(data: bytes) -> set[str]:
    """module.name of every class or function the pickle inside a torch.save file names."""
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        pickle_bytes = archive.read(next(n for n in archive.namelist() if n.endswith("data.pkl")))
    names, strings = set(), []
    for opcode, arg, _ in pickletools.genops(pickle_bytes):
        if opcode.name == "GLOBAL":
            names.add(arg.replace(" ", "."))
        elif opcode.name == "STACK_GLOBAL":  # module and name are the last two strings pushed
            names.add(".".join(strings[-2:]))
        elif isinstance(arg, str):
            strings.append(arg)
    return names
