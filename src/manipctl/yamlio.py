"""Strict YAML reading shared by every manipctl input file (robots, studies, campaigns).

A safe loader with YAML 1.2 exponent floats (``1e-3`` is a number, not a string) and duplicate-key
detection (reported with both line numbers, instead of silently keeping the last value).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["StrictYamlLoader", "YamlSyntaxError", "parse_strict_yaml", "parse_config_yaml"]


class StrictYamlLoader(yaml.SafeLoader):
    """Safe loader with YAML 1.2 exponent floats and duplicate-key detection."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self.duplicate_keys: list[str] = []

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first_line: dict[str, int] = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith(":merge"):
                    continue
                line = key_node.start_mark.line + 1
                if key_node.value in first_line:
                    self.duplicate_keys.append(
                        f"line {line}: duplicate key {key_node.value!r} "
                        f"(first given on line {first_line[key_node.value]})")
                else:
                    first_line[key_node.value] = line
        return super().construct_mapping(node, deep=deep)


StrictYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+
                   |[-+]?\.[0-9][0-9_]*[eE][-+]?[0-9]+)$""", re.X),
    list("-+0123456789."),
)


class YamlSyntaxError(ValueError):
    """The text is not valid YAML: ``what`` went wrong and ``where`` (" (line L, column C)" or "")."""

    def __init__(self, what: str, where: str = ""):
        self.what, self.where = what, where
        super().__init__(f"not valid YAML: {what}{where}")


def parse_strict_yaml(text: str) -> tuple[Any, list[str]]:
    """Parse ``text``; return (data, one message per duplicate key). Raises :class:`YamlSyntaxError`."""
    loader = StrictYamlLoader(text)
    try:
        data = loader.get_single_data()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        raise YamlSyntaxError(exc.problem or exc.context or "syntax error", where) from None
    except yaml.YAMLError as exc:
        raise YamlSyntaxError(" ".join(str(exc).split())) from None
    finally:
        loader.dispose()
    return data, loader.duplicate_keys


def parse_config_yaml(text: str, source: str) -> Any:
    """Parse a study or campaign file: :class:`~manipctl.errors.ConfigError` naming ``source`` on invalid YAML
    or duplicate keys (one line per duplicate)."""
    from manipctl.errors import ConfigError

    try:
        data, duplicates = parse_strict_yaml(text)
    except YamlSyntaxError as exc:
        raise ConfigError(f"{source}: not valid YAML{exc.where}: {exc.what}") from None
    if duplicates:
        raise ConfigError("\n".join(f"{source}: {d}" for d in duplicates))
    return data
