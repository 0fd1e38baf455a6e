"""The FBX node tree shared by the binary and ASCII parsers.

An FBX file, binary or ASCII, is a tree of named records, each with a list
of typed properties and a list of children. Both parsers produce the same
``FbxNode`` tree so that the scene reader never knows which encoding it read:

- names of records are as in the file (``Objects``, ``Model``, ``P`` ...);
- properties are ``int``, ``float``, ``bool``, ``str``, ``bytes`` or 1-D
  ``np.ndarray`` (typed arrays of binary files and ``*N { a: ... }`` arrays
  of ASCII 7.x files);
- object-name strings use the ASCII spelling ``Class::Name`` (binary files
  store ``Name\\x00\\x01Class``; the binary parser rewrites them).
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DeferredFbxNode", "FbxDocument", "FbxNode", "LazyArray", "LazyFbxNode"]


@dataclass(eq=False)
class FbxNode:
    name: str
    props: list = field(default_factory=list)
    children: list[FbxNode] = field(default_factory=list)

    def find(self, name: str) -> FbxNode | None:
        """First direct child called ``name``, or None."""
        for child in self.children:
            if child.name == name:
                return child
        return None

    def find_all(self, name: str) -> Iterator[FbxNode]:
        """Direct children called ``name``, in file order."""
        return (child for child in self.children if child.name == name)

    def array(self, dtype=np.float64) -> np.ndarray:
        """This record's values as one 1-D array.

        Binary and ASCII 7.x files hold one array property; ASCII 6.x files
        spell arrays as many scalar properties. Both give the same array.
        """
        if len(self.props) == 1 and isinstance(self.props[0], np.ndarray):
            return self.props[0].astype(dtype, copy=False)
        if not self.props:
            return np.zeros(0, dtype)
        return np.asarray(self.props, dtype=dtype)

    def child_array(self, name: str, dtype=np.float64) -> np.ndarray | None:
        """``self.find(name).array(dtype)``, or None when there is no such child."""
        child = self.find(name)
        return None if child is None else child.array(dtype)


class LazyArray:
    """An array property whose decoding waits for its first use.

    Parsers store one of these in a ``LazyFbxNode``'s props instead of the
    array: most of a file's array bytes are animation curves that a skeleton
    reader never looks at, and inflating them is most of the parse time.
    ``decode()`` returns the 1-D array and may raise ``CorruptFileError``.
    """

    __slots__ = ("_args", "_fn")

    def __init__(self, fn, *args) -> None:
        self._fn = fn
        self._args = args

    def decode(self) -> np.ndarray:
        return self._fn(*self._args)


class LazyFbxNode(FbxNode):
    """An ``FbxNode`` whose ``LazyArray`` props are decoded on first read.

    Reading ``props`` replaces every ``LazyArray`` by its array, so callers
    only ever see the types the module docstring lists.
    """

    def __init__(self, name: str, props: list, children: list[FbxNode], lazy: bool | None = None) -> None:
        """``lazy``: whether ``props`` holds a ``LazyArray`` (looked up when None)."""
        self.name = name
        self.children = children
        state = self.__dict__
        state["props"] = props
        state["_lazy"] = any(isinstance(p, LazyArray) for p in props) if lazy is None else lazy

    @property
    def props(self) -> list:
        props = self.__dict__["props"]
        if self.__dict__.get("_lazy", False):
            props[:] = [p.decode() if isinstance(p, LazyArray) else p for p in props]
            self.__dict__["_lazy"] = False
        return props

    @props.setter
    def props(self, value: list) -> None:
        self.__dict__["props"] = value
        self.__dict__["_lazy"] = any(isinstance(p, LazyArray) for p in value)


class DeferredFbxNode(FbxNode):
    """An ``FbxNode`` whose children are parsed on their first read.

    The binary parser makes one of these for each object under ``Objects``:
    a reader looks inside a fraction of them (a Model's properties, a
    cluster's arrays) and never inside the rest (NodeAttributes, Skin
    deformers, unskinned geometry). ``parse()`` returns the children and may
    raise ``CorruptFileError``; a failed parse raises again on the next read.
    ``select(names)`` gives the ``Properties70`` records (``P``) a reader
    asks for without parsing the others: for a ``Properties70`` block its
    own children, for an object the records of its ``Properties70``
    children (its other children unread).
    """

    def __init__(self, name: str, props: list, parse, select=None) -> None:
        self.name = name
        self.props = props
        self.__dict__["_parse"] = parse
        self.__dict__["_select"] = select

    def select(self, names: Collection[str]) -> list[FbxNode] | None:
        """The ``Properties70`` records (see the class docstring) whose first property is a string
        in ``names``, in file order; None where that shortcut does not apply (read ``children``)."""
        state = self.__dict__
        if "children" in state or state["_select"] is None:
            return None
        return state["_select"](names)

    def arrays(self, names: Collection[str]) -> dict[str, np.ndarray] | None:
        """An object's ``child_array(name)`` for each of ``names`` that it has, reading only
        those records; None where that shortcut does not apply (read ``children``)."""
        state = self.__dict__
        if "children" in state or state["_select"] is None:
            return None
        return state["_select"](names, read="arrays")

    def pose_nodes(self) -> list[tuple[object, np.ndarray | None]] | None:
        """A Pose object's ``(PoseNode/Node first prop, PoseNode/Matrix array or None)`` for each
        ``PoseNode`` whose ``Node`` has props, reading only those records; None where that
        shortcut does not apply (read ``children``)."""
        state = self.__dict__
        if "children" in state or state["_select"] is None:
            return None
        return state["_select"]((), read="pose")

    @property
    def children(self) -> list[FbxNode]:
        state = self.__dict__
        children = state.get("children")
        if children is None:
            children = state["children"] = state["_parse"]()
            del state["_parse"]
        return children

    @children.setter
    def children(self, value: list[FbxNode]) -> None:
        self.__dict__["children"] = value


@dataclass(eq=False)
class FbxDocument:
    version: int  # 7400 for "FBX 7.4", 6100 for "FBX 6.1"
    binary: bool
    root: FbxNode  # unnamed; its children are the file's top-level records
    encoding: str = "utf-8"  # of an ASCII file's text (a legacy code page when it is not UTF-8)
