"""YAML as panomap's configs read it: safe types only, no duplicate keys, bounded nesting.

PyYAML's ``safe_load`` keeps the last of two equal keys, so a config that sets
``train.learning_rate`` twice silently trains with the second; and a deeply nested document
(``[[[[...]]]]``) ends in a ``RecursionError`` traceback. Both are a :class:`yaml.YAMLError`
here, which the config loader turns into one sentence naming the file.
"""

from __future__ import annotations

from typing import Any

import yaml

# A config is sections of keys of scalars or short lists: three levels, a few more for lists.
MAX_DEPTH = 32


class _UniqueKeyLoader(yaml.SafeLoader):
    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, (str, int, float, bool)) or key is None:
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"the key '{key}' appears twice", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _depth(node: yaml.Node) -> int:
    """How deep the composed node tree goes, without recursing (a deep tree is the problem)."""
    deepest, todo = 0, [(node, 1)]
    while todo:
        n, d = todo.pop()
        deepest = max(deepest, d)
        if d > MAX_DEPTH:
            break
        if isinstance(n, yaml.SequenceNode):
            todo.extend((c, d + 1) for c in n.value)
        elif isinstance(n, yaml.MappingNode):
            todo.extend((v, d + 1) for _, v in n.value)
    return deepest


def strict_load(text: str) -> Any:
    """``yaml.safe_load`` that refuses duplicate keys and nesting deeper than ``MAX_DEPTH``."""
    loader = _UniqueKeyLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:  # the composer recurses once per level
            raise yaml.YAMLError(f"nested deeper than {MAX_DEPTH} levels") from None
        if node is None:
            return None
        if _depth(node) > MAX_DEPTH:
            raise yaml.YAMLError(f"nested deeper than {MAX_DEPTH} levels")
        return loader.construct_document(node)
    finally:
        loader.dispose()
