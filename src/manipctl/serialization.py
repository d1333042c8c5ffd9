"""The one lossless encoder of the pipeline's stage values (robot, trajectory, decomposition, design).

Every stage value has a ``to_data()`` (or ``to_dict()``) that returns plain JSON data built with
:func:`encode`, a ``from_data()`` (``from_dict()``) that rebuilds it with :func:`decode`, and a
``content_hash()``: the SHA-256 of :func:`canonical_json` of that data. The round trip is exact, bit for
bit, including through a JSON file:

* a Python or numpy float is written as a JSON number: :func:`json.dumps` writes ``repr(float)``, which
  reads back to the same float64 (``-0.0`` included); a non-finite float is ``{"__float__": "nan"}``,
  ``"-nan"`` (sign bit set), ``"inf"`` or ``"-inf"`` (strict JSON has no NaN or infinity; a NaN's payload
  bits are not kept, its sign is);
* an array is ``{"__ndarray__": dtype, "shape": [...], "data": ...}``: ``data`` is the nested list of its
  elements (floats as above, with non-finite elements as the strings ``"nan"``, ``"-nan"``, ``"inf"``, ``"-inf"``;
  complex arrays as ``[real part, imaginary part]``) when it has at most :data:`LIST_LIMIT` elements,
  else ``"base64"``: its little-endian bytes in base64 (the raw samples of a decomposition: compact and
  quick to read);
* tuples become lists (each ``from_data`` knows which fields are tuples), or with ``tuples=True``
  ``{"__tuple__": [...]}`` (for free-form data such as a study's records, which :func:`decode` gives back as
  tuples); numpy integers and booleans plain ``int`` and ``bool``; mapping keys must be strings that do not
  start with ``"__"``.

:func:`plain` is the lossy, untagged view for what people and other programs read (``--json`` outputs,
certificate files, reports, hashes of settings): the one converter of numpy values to plain JSON.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["LIST_LIMIT", "NONFINITE_MODES", "encode", "decode", "canonical_json", "content_hash", "dumps", "loads",
           "plain", "nonfinite_paths"]

#: Arrays with more elements than this are stored as base64 bytes instead of nested lists.
LIST_LIMIT = 4096

_NONFINITE = {"nan": math.nan, "-nan": -math.nan, "inf": math.inf, "-inf": -math.inf}


def _float_tag(f: float) -> str:
    if math.isnan(f):
        return "-nan" if math.copysign(1.0, f) < 0 else "nan"
    return "inf" if f > 0 else "-inf"


def _encode_real_list(a: np.ndarray):
    if a.dtype.kind == "f":
        if np.isfinite(a).all():
            return a.astype(np.float64, copy=False).tolist() if a.dtype != np.float64 else a.tolist()
        flat = [x if math.isfinite(x) else _float_tag(x) for x in a.astype(np.float64).ravel().tolist()]
        return np.array(flat, dtype=object).reshape(a.shape).tolist() if a.ndim else flat[0]
    return a.tolist()


def _encode_array(a: np.ndarray) -> dict:
    dt = a.dtype
    if dt.kind not in "biufc":
        raise TypeError(f"encode: arrays of dtype {dt} are not supported")
    out: dict[str, Any] = {"__ndarray__": dt.newbyteorder("<").str if dt.byteorder == ">" else dt.str,
                           "shape": list(a.shape)}
    if a.size > LIST_LIMIT:
        out["base64"] = base64.b64encode(np.ascontiguousarray(a, dtype=dt.newbyteorder("<")).tobytes()).decode("ascii")
    elif dt.kind == "c":
        out["data"] = [_encode_real_list(a.real), _encode_real_list(a.imag)]
    else:
        out["data"] = _encode_real_list(a)
    return out


def encode(value: Any, *, tuples: bool = False) -> Any:
    """Plain JSON data of ``value`` (see the module docstring); objects with ``to_data`` use it; ``tuples``
    tags tuples so that :func:`decode` rebuilds them.

    Raises
    ------
    TypeError
        For a value of a type the format does not cover.
    """
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else {"__float__": _float_tag(f)}
    if isinstance(value, np.ndarray):
        return _encode_array(value)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str) or k.startswith("__"):
                raise TypeError(f"encode: mapping keys must be strings not starting with '__' (got {k!r})")
            out[k] = encode(v, tuples=tuples)
        return out
    if tuples and isinstance(value, tuple):
        return {"__tuple__": [encode(v, tuples=True) for v in value]}
    if isinstance(value, (list, tuple)):
        return [encode(v, tuples=tuples) for v in value]
    if hasattr(value, "to_data"):
        return value.to_data()
    raise TypeError(f"encode: cannot encode a {type(value).__name__}")


def _decode_real(data, dtype: np.dtype, shape) -> np.ndarray:
    if dtype.kind == "f":
        def conv(x):
            if isinstance(x, list):
                return [conv(y) for y in x]
            return _NONFINITE[x] if isinstance(x, str) else x
        data = conv(data)
    return np.array(data, dtype=dtype).reshape(shape)


def _decode_array(d: Mapping) -> np.ndarray:
    dtype = np.dtype(d["__ndarray__"])
    shape = tuple(int(s) for s in d["shape"])
    if "base64" in d:
        raw = base64.b64decode(d["base64"])
        a = np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
        return a.astype(dtype.newbyteorder("="), copy=False)
    if dtype.kind == "c":
        re, im = d["data"]
        part = np.dtype(np.float64 if dtype.itemsize == 16 else np.float32)
        a = np.empty(shape, dtype=dtype)
        a.real = _decode_real(re, part, shape)
        a.imag = _decode_real(im, part, shape)
        return a
    return _decode_real(d["data"], dtype, shape)


def decode(data: Any) -> Any:
    """Inverse of :func:`encode` for arrays, floats and tagged tuples (lists stay lists, mappings stay dicts)."""
    if isinstance(data, Mapping):
        if "__ndarray__" in data:
            return _decode_array(data)
        if "__float__" in data:
            return _NONFINITE[data["__float__"]]
        if "__tuple__" in data:
            return tuple(decode(v) for v in data["__tuple__"])
        return {k: decode(v) for k, v in data.items()}
    if isinstance(data, list):
        return [decode(v) for v in data]
    return data


def canonical_json(data: Any) -> str:
    """Canonical text of encoded ``data``: sorted keys, no spaces, strict JSON (no NaN/inf)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def content_hash(data: Any) -> str:
    """SHA-256 (hex) of :func:`canonical_json` of encoded ``data``."""
    return hashlib.sha256(canonical_json(data).encode("ascii")).hexdigest()


def cached_content_hash(obj: Any) -> str:
    """:func:`content_hash` of ``obj.to_data()``, computed once and kept on the (frozen) object."""
    h = obj.__dict__.get("_content_hash")
    if h is None:
        h = content_hash(obj.to_data())
        object.__setattr__(obj, "_content_hash", h)
    return h


def dumps(data: Any) -> str:
    """Readable strict JSON of encoded ``data`` (indent 1, sorted keys) for files."""
    return json.dumps(data, sort_keys=True, indent=1, allow_nan=False) + "\n"


def loads(text: str) -> Any:
    """Parse JSON text written by :func:`dumps` (the encoded data; call ``from_data`` on it)."""
    return json.loads(text)


# ------------------------------------------------------------------------------------------------
# plain JSON views (lossy): reports, --json outputs and hashes of settings
# ------------------------------------------------------------------------------------------------
#: How :func:`plain` writes a non-finite float: ``"null"``: NaN as None (JSON null), infinities as the
#: strings ``"inf"`` / ``"-inf"``; ``"string"``: NaN as ``"nan"`` too; ``"none"``: every non-finite float as
#: None; ``"keep"``: the float as it is.
NONFINITE_MODES = ("null", "string", "none", "keep")


def plain(value: Any, *, nonfinite: str = "null", str_keys: bool = True, objects: bool = False) -> Any:
    """A plain-JSON view of ``value``: numpy arrays as nested lists, numpy scalars as Python ones, tuples
    as lists, non-finite floats as ``nonfinite`` says (:data:`NONFINITE_MODES`), mapping keys as ``str``
    when ``str_keys``. Lossy and untagged, unlike :func:`encode`: for what people and other programs read
    (``--json`` outputs, certificate files, run-folder JSON, reports) and for hashing settings.

    With ``objects``, other values become data too: a dataclass instance the mapping of its fields, an object
    with ``to_dict`` what that returns, anything else that is not JSON data its ``repr`` (settings that hold
    study or option objects); without it they pass through unchanged.

    A 0-d real array becomes a float (its ``float()``); a finite real or integer array takes numpy's
    ``tolist`` (the same values and Python types as the element-wise conversion, at C speed).
    """
    if nonfinite not in NONFINITE_MODES:
        raise ValueError(f"plain: nonfinite must be one of {NONFINITE_MODES} (got {nonfinite!r})")
    return _plain(value, nonfinite, str_keys, objects)


def _plain(v: Any, nonfinite: str, str_keys: bool, objects: bool) -> Any:
    if isinstance(v, np.ndarray):
        if v.ndim == 0:
            return _plain(float(v) if v.dtype.kind in "biuf" else v.item(), nonfinite, str_keys, objects)
        if v.dtype.kind in "iub" or (v.dtype.kind == "f" and (nonfinite == "keep" or np.isfinite(v).all())):
            return v.tolist()
        return [_plain(x, nonfinite, str_keys, objects) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x, nonfinite, str_keys, objects) for x in v]
    if isinstance(v, Mapping):
        return {(str(k) if str_keys else k): _plain(x, nonfinite, str_keys, objects) for k, x in v.items()}
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isfinite(f) or nonfinite == "keep":
            return f
        if nonfinite == "none" or (nonfinite == "null" and math.isnan(f)):
            return None
        if math.isnan(f):
            return "nan"
        return "inf" if f > 0 else "-inf"
    if isinstance(v, np.generic):
        return v.item()
    if objects and not (v is None or isinstance(v, (str, int))):
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {f.name: _plain(getattr(v, f.name), nonfinite, str_keys, objects) for f in dataclasses.fields(v)}
        if hasattr(v, "to_dict"):
            return _plain(v.to_dict(), nonfinite, str_keys, objects)
        return repr(v)
    return v


def nonfinite_paths(value: Any, path: str = "") -> list[str]:
    """Where ``value`` holds non-finite floats: ``"key.sub[i][j]"`` paths (``"(top level)"`` for a bare
    float), in order; what a ``--json`` output reports beside the nulls :func:`plain` writes for them."""
    bad: list[str] = []
    _nonfinite_paths(value, path, bad)
    return bad


def _nonfinite_paths(v: Any, path: str, bad: list[str]) -> None:
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            bad.append(path or "(top level)")
    elif isinstance(v, np.ndarray):
        if v.dtype.kind == "f" and not np.isfinite(v).all():  # complex entries are not floats: never reported
            _nonfinite_paths(v.tolist(), path, bad)
    elif isinstance(v, Mapping):
        for k, x in v.items():
            _nonfinite_paths(x, f"{path}.{k}" if path else str(k), bad)
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            _nonfinite_paths(x, f"{path}[{i}]", bad)
