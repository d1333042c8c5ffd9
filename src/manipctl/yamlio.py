"""Strict YAML reading shared by every manipctl input file (robots, studies, campaigns).

A safe loader with YAML 1.2 exponent floats (``1e-3`` is a number, not a string), duplicate-key
detection (reported with both line numbers, instead of silently keeping the last value) and a nesting
limit; :func:`read_input_text` reads a file with a size cap (1 MiB: the files are small, and an endless
input must not be read until the memory runs out).
"""

from __future__ import annotations

import os
import re
from typing import Any

import yaml
import yaml.composer

__all__ = ["InputFileError", "StrictYamlLoader", "YamlSyntaxError", "parse_config_yaml", "parse_strict_yaml",
           "read_input_text"]


class InputFileError(ValueError):
    """An input file that cannot be read as text: ``reason`` is one line (missing, too large, not UTF-8, ...)."""

    def __init__(self, path: str, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{path}: {reason}")


def read_input_text(path: str | os.PathLike, max_bytes: int | None = None) -> str:
    """The UTF-8 text of a small input file (robot, study, campaign), reading at most ``max_bytes`` + 1
    bytes (default :data:`manipctl.limits.MAX_INPUT_BYTES`): a larger or endless input (``/dev/zero``,
    a FIFO that never ends) is refused after that much, never read to the end.

    Raises
    ------
    InputFileError
        One line: not found, a folder, unreadable, larger than the cap, not UTF-8.
    """
    from manipctl.limits import MAX_INPUT_BYTES

    cap = MAX_INPUT_BYTES if max_bytes is None else int(max_bytes)
    p = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            data = fh.read(cap + 1)
    except FileNotFoundError:
        raise InputFileError(p, "file not found") from None
    except IsADirectoryError:
        raise InputFileError(p, "is a directory, not a file") from None
    except OSError as exc:
        raise InputFileError(p, f"cannot read file: {' '.join((exc.strerror or str(exc)).split())}") from None
    if len(data) > cap:
        raise InputFileError(p, f"larger than {cap} bytes ({cap >> 20} MiB), the limit of an input file "
                                "(an endless or binary input?)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(p, f"not UTF-8 text (byte {exc.start})") from None


class StrictYamlLoader(yaml.SafeLoader):
    """Safe loader with YAML 1.2 exponent floats, duplicate-key detection and a nesting limit
    (:data:`manipctl.limits.MAX_YAML_DEPTH`: deeper input is a syntax error, not a RecursionError)."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self.duplicate_keys: list[str] = []
        self._depth = 0

    def compose_node(self, parent, index):
        from manipctl.limits import MAX_YAML_DEPTH

        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise yaml.composer.ComposerError(None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels", mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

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
    except RecursionError:  # pragma: no cover - the depth limit comes first
        raise YamlSyntaxError("nesting too deep") from None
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
