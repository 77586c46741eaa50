"""Object graphs as plain data and back: what a checkpoint holds.

A checkpoint is a file a user can be handed, so reading it must not be able to run code: it
is read by `torch.load(weights_only=True)` with nothing added to torch's allow-list, which
admits only tensors, numbers, strings, lists and dicts. `PlainEncoder.encode` turns an object
graph into such data:

- None, bool, int, float, str, bytes and tensors stay as they are;
- every other value becomes a node, a dict whose key "~" says what it was: "list", "dict"
  (its items as [key, value] pairs, so that keys may be ints or tuples), "tuple", "set",
  "frozenset", "ndarray" (the array as a tensor), "numpy" (a NumPy scalar as a 0-d tensor),
  "path", "device", "dtype", "generator" (torch.Generator's state), or "object": an instance
  of a registered class, stored as its class's name and its `__getstate__()` (a dict);
- a list, dict, set, array or object met a second time becomes {"~": "ref", "#": n}, n its
  first node's number, so that shared objects (a keyframe in its submap and in the map's
  index) and cycles come back shared, as pickle's memo would bring them back.

`PlainDecoder.decode` rebuilds only the classes of the registry it is given, and only by
`cls.__new__(cls)` and then `__setstate__(state)` (or the instance dict): never a
constructor, never a callable the file names. Anything else in the file (an unknown class
name, a malformed node) is a ValueError naming it. One encoder, or one decoder, spans all the
values of one file, so that references between them resolve; decode in the order encoded.
"""

from __future__ import annotations

import pathlib

import numpy as np
import torch

KIND = "~"
NUMBER = "#"


def class_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


class PlainEncoder:
    def __init__(self, classes):
        self.classes = {class_name(c): c for c in classes}
        self._numbers: dict[int, tuple[int, object]] = {}  # id -> (node number, the object)

    def encode(self, value, where: str = "value"):
        """`value` as plain data; TypeError naming `where` (a path such as
        value.map.submaps[2]) for a value that is neither plain nor registered."""
        if type(value) in _AS_THEY_ARE:  # exact types: np.float64 is a float, an IntEnum an int
            return value
        seen = self._numbers.get(id(value))
        if seen is not None:
            return {KIND: "ref", NUMBER: seen[0]}
        if isinstance(value, np.generic):
            return {KIND: "numpy", "value": _array_tensor(np.asarray(value), where)}
        if isinstance(value, pathlib.PurePath):
            return {KIND: "path", "value": str(value)}
        if isinstance(value, torch.device):
            return {KIND: "device", "value": str(value)}
        if isinstance(value, torch.dtype):
            return {KIND: "dtype", "value": str(value).removeprefix("torch.")}
        if isinstance(value, torch.Generator):
            return {KIND: "generator", "device": str(value.device), "state": value.get_state()}
        if type(value) is tuple:  # a named tuple is a class: registered or refused
            items = [self.encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
            return {KIND: "tuple", "items": items}
        number = len(self._numbers)
        self._numbers[id(value)] = (number, value)  # kept alive: ids stay unique while encoding
        if type(value) is list:
            items = [self.encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
            return {KIND: "list", NUMBER: number, "items": items}
        if type(value) is dict:
            return self._dict(value, number, where, lambda k: f"{where}[{k!r}]")
        if type(value) in (set, frozenset):
            items = [self.encode(v, f"{where} item") for v in value]
            return {KIND: type(value).__name__, NUMBER: number, "items": items}
        if type(value) is np.ndarray:
            return {KIND: "ndarray", NUMBER: number, "value": _array_tensor(value, where)}
        name = class_name(type(value))
        if name not in self.classes:
            raise TypeError(
                f"{where}: a {name} is neither plain data nor one of the classes a checkpoint "
                "may hold"
            )
        getstate = getattr(value, "__getstate__", None)  # Python 3.10's object has none
        state = getstate() if getstate is not None else value.__dict__
        if state is None:  # 3.11's object.__getstate__ of an empty instance
            state = {}
        if not isinstance(state, dict):
            raise TypeError(f"{where}: {name}.__getstate__() gave a {type(state).__name__}")
        if id(state) in self._numbers:
            raise TypeError(f"{where}: {name}.__getstate__() gave a dict met before")
        state_number = len(self._numbers)
        self._numbers[id(state)] = (state_number, state)
        fields = self._dict(state, state_number, where, lambda k: f"{where}.{k}")
        return {KIND: "object", NUMBER: number, "class": name, "state": fields}

    def _dict(self, value: dict, number: int, where: str, where_of) -> dict:
        items = [
            [self.encode(k, f"{where} key {k!r}"), self.encode(v, where_of(k))]
            for k, v in value.items()
        ]
        return {KIND: "dict", NUMBER: number, "items": items}


class PlainDecoder:
    def __init__(self, classes):
        self.classes = {class_name(c): c for c in classes}
        self._objects: dict[int, object] = {}

    def decode(self, data):
        """PlainEncoder.encode's output -> the value; ValueError for anything else."""
        if data is None or isinstance(data, (bool, int, float, str, bytes, torch.Tensor)):
            return data
        if not isinstance(data, dict) or not isinstance(data.get(KIND), str):
            raise ValueError(f"not a plain-state node: a {type(data).__name__}")
        kind = data[KIND]
        try:
            return self._decode(kind, data)
        except (KeyError, TypeError, IndexError, RuntimeError) as error:
            raise ValueError(f"a damaged {kind!r} node ({type(error).__name__}: {error})") from None

    def _register(self, data: dict, value):
        number = data[NUMBER]
        if not isinstance(number, int) or number in self._objects:
            raise ValueError(f"node number {number!r} is not a new one")
        self._objects[number] = value
        return value

    def _decode(self, kind: str, data: dict):
        if kind == "ref":
            number = data[NUMBER]
            if number not in self._objects:
                raise ValueError(f"a reference to node {number!r}, which comes nowhere before it")
            return self._objects[number]
        if kind == "tuple":
            return tuple(self.decode(v) for v in data["items"])
        if kind == "list":
            out = self._register(data, [])
            out.extend(self.decode(v) for v in data["items"])
            return out
        if kind == "dict":
            out = self._register(data, {})
            for key, value in data["items"]:
                out[self.decode(key)] = self.decode(value)
            return out
        if kind == "set":
            out = self._register(data, set())
            out.update(self.decode(v) for v in data["items"])
            return out
        if kind == "frozenset":  # immutable: numbered after its items, which cannot refer to it
            items = [self.decode(v) for v in data["items"]]
            return self._register(data, frozenset(items))
        if kind == "ndarray":
            return self._register(data, _tensor(data["value"]).numpy())
        if kind == "numpy":
            return _tensor(data["value"]).numpy()[()]
        if kind == "path":
            return pathlib.Path(_string(data["value"]))
        if kind == "device":
            return torch.device(_string(data["value"]))
        if kind == "dtype":
            dtype = getattr(torch, _string(data["value"]), None)
            if not isinstance(dtype, torch.dtype):
                raise ValueError(f"{data['value']!r} is not a torch dtype")
            return dtype
        if kind == "generator":
            generator = torch.Generator(device=_string(data["device"]))
            generator.set_state(_tensor(data["state"]))
            return generator
        if kind == "object":
            name = _string(data["class"])
            cls = self.classes.get(name)
            if cls is None:
                raise ValueError(f"class {name!r} is not one a checkpoint may hold")
            # Numbered before its state is read: the state may refer back to it (a cycle).
            instance = self._register(data, cls.__new__(cls))
            state = self.decode(data["state"])
            if not isinstance(state, dict):
                raise ValueError(f"the state of a {name} is a {type(state).__name__}")
            if hasattr(cls, "__setstate__"):
                instance.__setstate__(state)
            else:
                instance.__dict__.update(state)
            return instance
        raise ValueError(f"unknown node kind {kind!r}")


_AS_THEY_ARE = (type(None), bool, int, float, str, bytes, torch.Tensor, torch.nn.Parameter)


def _array_tensor(array: np.ndarray, where: str) -> torch.Tensor:
    """A copy of `array` as a tensor of its dtype; TypeError naming `where` for a dtype torch
    lacks (strings, Python objects)."""
    try:
        return torch.from_numpy(np.array(array, order="C", copy=True))  # 0-d stays 0-d
    except TypeError:
        raise TypeError(f"{where}: a NumPy {array.dtype} array is not plain data") from None


def _tensor(value) -> torch.Tensor:
    if not isinstance(value, torch.Tensor):
        raise ValueError(f"a tensor was expected, not a {type(value).__name__}")
    return value


def _string(value) -> str:
    if not isinstance(value, str):
        raise ValueError(f"a string was expected, not a {type(value).__name__}")
    return value
