"""glc_slam.io.plain_state: object graphs as plain data (what checkpoints hold) and back."""

import io
import pathlib

import numpy as np
import pytest
import torch

from glc_slam.io.plain_state import PlainDecoder, PlainEncoder
from pickle_scan import pickled_globals


class Node:
    def __init__(self, name):
        self.name = name
        self.children = []
        self.parent = None


class Marked:
    """Its constructor leaves a mark: decoding must not call it."""

    built = 0

    def __init__(self):
        Marked.built += 1
        self.value = 1


class WithState:
    def __init__(self, secret):
        self.secret = secret
        self.cache = "rebuilt, not stored"

    def __getstate__(self):
        return {"secret": self.secret}

    def __setstate__(self, state):
        self.secret = state["secret"]
        self.cache = "rebuilt, not stored"


CLASSES = [Node, Marked, WithState]


def _through_a_file(*values, classes=CLASSES):
    """values -> encoded -> torch.save -> torch.load(weights_only=True) -> decoded."""
    encoder = PlainEncoder(classes)
    buffer = io.BytesIO()
    torch.save([encoder.encode(v) for v in values], buffer)
    buffer.seek(0)
    loaded = torch.load(buffer, weights_only=True)  # torch's allow-list, nothing added
    decoder = PlainDecoder(classes)
    return [decoder.decode(v) for v in loaded], buffer.getvalue()


def test_plain_values_tensors_arrays_and_containers_come_back_equal():
    generator = torch.Generator().manual_seed(7)
    value = {
        "ints": [1, -2, 3],
        (4, "key"): {"nested": (1.5, None, True, "text", b"raw")},
        5: {1, 2, 3},
        "frozen": frozenset({"a"}),
        "tensor": torch.arange(6, dtype=torch.float16).reshape(2, 3),
        "array": np.arange(12, dtype=np.float64).reshape(3, 4)[:, ::2],  # not contiguous
        "bools": np.array([True, False]),
        "scalar": np.float32(2.5),
        "int64": np.int64(-3),
        "path": pathlib.Path("/tmp/some/file.pt"),
        "device": torch.device("cpu"),
        "dtype": torch.float64,
        "generator": generator,
    }
    (back,), data = _through_a_file(value)
    assert back["ints"] == [1, -2, 3]
    assert back[(4, "key")] == {"nested": (1.5, None, True, "text", b"raw")}
    assert back[5] == {1, 2, 3} and back["frozen"] == frozenset({"a"})
    assert torch.equal(back["tensor"], value["tensor"]) and back["tensor"].dtype == torch.float16
    assert isinstance(back["array"], np.ndarray) and np.array_equal(back["array"], value["array"])
    assert back["bools"].dtype == bool
    assert type(back["scalar"]) is np.float32 and back["scalar"] == 2.5
    assert type(back["int64"]) is np.int64 and back["int64"] == -3
    assert back["path"] == value["path"] and back["device"] == torch.device("cpu")
    assert back["dtype"] is torch.float64
    # The generator continues where the original does.
    assert torch.equal(
        torch.rand(5, generator=back["generator"]), torch.rand(5, generator=generator)
    )
    assert list(back) == list(value)  # dict order kept
    assert not any(n.startswith(("numpy", "pathlib", "builtins")) for n in pickled_globals(data))


def test_shared_objects_and_cycles_come_back_shared():
    root, child = Node("root"), Node("child")
    child.parent = root
    root.children.append(child)
    shared = [1, 2]
    index = {"root": root, "child": child, "shared_a": shared, "shared_b": shared}
    (back_root, back_index), data = _through_a_file(root, index)
    assert back_root.children[0].parent is back_root  # the cycle
    assert back_index["root"] is back_root and back_index["child"] is back_root.children[0]
    assert back_index["shared_a"] is back_index["shared_b"]
    assert back_root.name == "root" and back_root.children[0].name == "child"
    names = pickled_globals(data)
    assert not any(n.startswith("test_plain_state") for n in names), names
    assert all(n.startswith(("torch", "collections")) for n in names), names


def test_objects_are_rebuilt_without_their_constructor_through_their_setstate():
    marked = Marked()
    built = Marked.built
    (back, with_state), _ = _through_a_file(marked, WithState("kept"))
    assert Marked.built == built and type(back) is Marked and back.value == 1
    assert with_state.secret == "kept" and with_state.cache == "rebuilt, not stored"


def test_a_value_neither_plain_nor_registered_is_refused_naming_where():
    class Stranger:
        pass

    encoder = PlainEncoder(CLASSES)
    node = Node("root")
    node.children.append(Stranger())
    with pytest.raises(
        TypeError, match=r"root\[.node.\]\.children\[0\]: a .*Stranger is neither plain"
    ):
        encoder.encode({"node": node}, "root")
    with pytest.raises(TypeError, match="value: a NumPy <U1 array is not plain data"):
        PlainEncoder(CLASSES).encode(np.array(["x"]))
    with pytest.raises(TypeError, match="collections.OrderedDict"):
        PlainEncoder(CLASSES).encode(__import__("collections").OrderedDict(a=1))


def test_a_crafted_or_damaged_file_is_refused_naming_what_is_wrong():
    encoded = PlainEncoder(CLASSES).encode(Node("x"))
    # A class the decoder was not given, even one that exists.
    with pytest.raises(ValueError, match="class 'os.system' is not one a checkpoint may hold"):
        PlainDecoder(CLASSES).decode({**encoded, "class": "os.system"})
    with pytest.raises(ValueError, match="is not one a checkpoint may hold"):
        PlainDecoder([Marked]).decode(encoded)
    with pytest.raises(ValueError, match="a reference to node 3"):
        PlainDecoder(CLASSES).decode({"~": "ref", "#": 3})
    with pytest.raises(ValueError, match="unknown node kind 'lambda'"):
        PlainDecoder(CLASSES).decode({"~": "lambda"})
    with pytest.raises(ValueError, match="a damaged 'list' node"):
        PlainDecoder(CLASSES).decode({"~": "list", "#": 0})
    with pytest.raises(ValueError, match="not a torch dtype"):
        PlainDecoder(CLASSES).decode({"~": "dtype", "value": "manual_seed"})
    with pytest.raises(ValueError, match="not a plain-state node"):
        PlainDecoder(CLASSES).decode([1, 2])
