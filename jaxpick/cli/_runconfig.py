"""Run configs for the commands that are not ``jaxpick-train``: a JSON file plus ``--set``.

A command's configurable options are its argparse options (one list: the parser). Its shipped
config (``configs/<name>.json``) holds a value for every one of them and is where the defaults
live; :func:`config_parser` reads it into the parser's defaults, so ``--help`` shows them.
``--config FILE`` replaces the shipped file, flags given on the command line come next, and
``--set KEY=VALUE`` last. :func:`resolve` checks every value from a file or ``--set`` with the
option's own argparse type and choices through the one config mechanism
(:func:`jaxpick._config.check_values`), which raises a one-line ``ConfigError`` naming the file
(or ``--set``), the key and the value. :func:`write_resolved` writes what ran next to the
outputs, as ``jaxpick-train`` writes its ``config.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
from collections.abc import Callable, Sequence
from typing import Any

from jaxpick._config import check_values, parse_overrides, read_config_file

_NOT_CONFIG = {"help", "debug", "config", "set"}


def _options(ap: argparse.ArgumentParser) -> dict[str, argparse.Action]:
  """The configurable options of a parser: every optional argument but help/debug/config/set."""
  return {a.dest: a for a in ap._actions
          if a.option_strings and a.dest not in _NOT_CONFIG}


def _checker(action: argparse.Action) -> Callable[[Any], Any]:
  """The check of an option's JSON value: the option's own type and choices."""
  many = (action.nargs in ("+", "*") or isinstance(action.nargs, int)
          or isinstance(action, argparse._AppendAction))

  def check(value: Any) -> Any:
    if action.nargs == 0:   # store_true / store_false
      if not isinstance(value, bool):
        raise ValueError("must be true or false")
      return value
    if many:
      if not isinstance(value, list) or (action.nargs == "+" and not value):
        raise ValueError("must be a non-empty list" if action.nargs == "+" else "must be a list")
      if isinstance(action.nargs, int) and len(value) != action.nargs:
        raise ValueError(f"must be a list of {action.nargs}")
    elif value is None:
      if action.default is None:
        return None
      raise ValueError("must not be null")
    out = [_one(action, v, many) for v in (value if many else [value])]
    return out if many else out[0]
  return check


def _one(action: argparse.Action, v: Any, many: bool) -> Any:
  if isinstance(v, bool):   # JSON true / false for an option that takes a value
    numeric = action.type in (int, float) or any(
        w in getattr(action.type, "__name__", "") for w in ("integer", "number"))
    raise ValueError(f"must be {'a number' if numeric else 'a string'}, not true or false")
  if isinstance(v, (dict, list)):
    raise ValueError("must be a single value" + ("s" if many else ""))
  try:
    conv = action.type(str(v)) if action.type is not None else str(v)
  except (argparse.ArgumentTypeError, TypeError, ValueError) as e:
    raise ValueError(str(e) or "bad value") from None
  if action.choices is not None and conv not in action.choices:
    raise ValueError(f"must be one of {', '.join(map(str, action.choices))}")
  return conv


def _apply(options: dict[str, argparse.Action], values: dict, source: str,
           sources: dict | None = None) -> dict:
  return check_values(values, {k: _checker(a) for k, a in options.items()}, source, sources)


def config_parser(make: Callable[[], argparse.ArgumentParser], shipped: str
                  ) -> argparse.ArgumentParser:
  """``make()``'s parser with ``--config`` / ``--set`` and its defaults from ``shipped``.

  Raises:
    ConfigError: the shipped config names an unknown option or a bad value.
  """
  ap = make()
  ap.add_argument("--config", default=shipped,
                  help="run config (JSON; the shipped ones are in configs/); flags given on "
                       "the command line override it, --set overrides both")
  ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                  help="override one config value (JSON value, e.g. samples=8, "
                       "modes='[\"pick_one\"]'); repeatable")
  d, src = read_config_file(shipped)
  options = _options(ap)
  for k, v in _apply(options, d, src).items():
    options[k].default = v
  return ap


def resolve(make: Callable[[], argparse.ArgumentParser], shipped: str,
            argv: Sequence[str] | None) -> tuple[argparse.Namespace, argparse.ArgumentParser,
                                                 dict]:
  """Parses ``argv`` against the run config.

  Returns:
    ``(namespace, parser, record)``: the resolved options, the parser (for ``ap.error``) and
    ``{"config": file, "values": {key: value}, "from_command_line": [...], "set": [...]}``
    for :func:`write_resolved`.
  """
  ap = config_parser(make, shipped)
  args = ap.parse_args(argv)
  options = _options(ap)
  # which options were given on the command line: parse again with every default suppressed
  probe = config_parser(make, shipped)
  for a in probe._actions:
    a.default = argparse.SUPPRESS
  given = set(vars(probe.parse_args(argv))) - _NOT_CONFIG
  if args.config != shipped:
    d, src = read_config_file(args.config)
    for k, v in _apply(options, d, src).items():
      if k not in given:
        setattr(args, k, v)
  sets, sources = parse_overrides(args.set)
  for k, v in _apply(options, sets, "--set", sources).items():
    setattr(args, k, v)
  record = {"config": str(args.config), "from_command_line": sorted(given), "set": list(args.set),
            "values": {k: _jsonable(getattr(args, k)) for k in sorted(options)}}
  return args, ap, record


def _jsonable(v):
  if isinstance(v, tuple):
    return list(v)
  if isinstance(v, os.PathLike):
    return os.fspath(v)
  return v


def write_resolved(record: dict, out_dir: str | os.PathLike, name: str = "config.json"
                   ) -> pathlib.Path:
  """Writes the resolved run config (:func:`resolve`'s record) into ``out_dir``."""
  out = pathlib.Path(out_dir)
  out.mkdir(parents=True, exist_ok=True)
  path = out / name
  path.write_text(json.dumps(record, indent=1))
  return path
