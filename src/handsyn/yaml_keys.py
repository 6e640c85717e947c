"""Duplicate keys in a YAML file: YAML keeps the last of two equal keys of one mapping silently.

Used by the readers of user-written YAML (robot descriptions, reaction tables) so that a key given twice (a joint
limit, a reaction, an alias) is an error naming its line instead of a value replaced unseen.
"""
from __future__ import annotations

import os
from collections import deque

import yaml

from handsyn.errors import InputError, excerpt

__all__ = ["check_duplicate_keys"]


def check_duplicate_keys(path: str | os.PathLike[str], root: yaml.Node | None) -> None:
    """Raise :class:`InputError` if a mapping of the composed YAML tree ``root`` gives one key twice.

    Parameters
    ----------
    path : path-like
        The file, for the message.
    root : yaml.Node or None
        ``yaml.compose(text)``; None (an empty document) passes. Merge keys (``<<``) are not counted; nodes shared
        through aliases are walked once.

    Raises
    ------
    InputError
        Naming the file, the 1-based line of the second occurrence and the key.
    """
    seen: set[int] = set()
    todo = deque([root] if root is not None else [])
    while todo:   # breadth first: the first duplicate in document order within each level
        node = todo.popleft()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            keys: set[str] = set()
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value != "<<":
                    if k.value in keys:
                        raise InputError(f"{path}: line {k.start_mark.line + 1}: key {excerpt(k.value)} is given "
                                         "twice in the same mapping (YAML would keep the last one silently)")
                    keys.add(k.value)
                todo.extend((k, v))
        elif isinstance(node, yaml.SequenceNode):
            todo.extend(node.value)
