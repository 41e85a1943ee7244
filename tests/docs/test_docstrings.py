"""The public API (``clusterspace.__all__``) is documented, in the manner of python-control's
``control/tests/docstrings_test.py``: every public function, and every public method and property of the
public classes, has a numpydoc docstring with a one-line summary, a ``Parameters`` section naming every
parameter of its signature (a class's constructor parameters in the class docstring) and nothing else, and
a ``Returns`` section when it returns something. The ``Examples`` of the main docstrings run as doctests.

The numpydoc sections are parsed here (numpydoc is not a dependency): a section is a title underlined
with dashes; an entry of ``Parameters`` is a line at the section's indentation, ``name : type`` or
``a, b : type`` (``*args``/``**kwargs`` with their stars).
"""

from __future__ import annotations

import dataclasses
import doctest
import functools
import inspect
import io
from collections.abc import Callable, Iterator
from typing import Any

import pytest

import clusterspace

#: The docstrings that must have runnable examples (issue 26).
EXAMPLES = ("cluster", "ClusterDefinition.forward", "ClusterDefinition.inverse", "load_mission",
            "simulate", "simulate_batch", "ClusterController.step", "wrap", "parse_angle")


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of ``doc``: title -> its lines (the summary and text before the first section
    under ``""``)."""
    lines = inspect.cleandoc(doc).splitlines()
    found: dict[str, list[str]] = {"": []}
    current, i = "", 0
    while i < len(lines):
        title = lines[i].strip()
        underline = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if title and underline and set(underline) == {"-"} and len(underline) == len(title):
            current, i = title, i + 2
            found[current] = []
            continue
        found[current].append(lines[i])
        i += 1
    return found


def documented_parameters(doc: str) -> list[str]:
    """The names the ``Parameters`` section of ``doc`` describes, stars stripped."""
    names = []
    for line in sections(doc).get("Parameters", []):
        if line.strip() and line == line.lstrip():
            names += [name.strip().lstrip("*") for name in line.split(" : ")[0].split(",")]
    return names


@dataclasses.dataclass(frozen=True)
class Public:
    """A public callable to check: its name, the object, and what to check of it."""

    name: str
    obj: Any
    kind: str   # "function", "method" (drop self/cls), "class" (constructor), "property", "exception"

    def __str__(self) -> str:
        return self.name


def signature_parameters(item: Public) -> list[str]:
    """The parameters of ``item``'s signature that its docstring must describe."""
    obj = item.obj.__func__ if isinstance(item.obj, classmethod | staticmethod) else item.obj
    parameters = list(inspect.signature(obj).parameters)
    if item.kind == "method" and not isinstance(item.obj, staticmethod):
        parameters = parameters[1:]   # self, cls
    return parameters


def returns_something(item: Public) -> bool:
    obj = item.obj.__func__ if isinstance(item.obj, classmethod | staticmethod) else item.obj
    return inspect.signature(obj).return_annotation not in ("None", None, inspect.Signature.empty)


def problems(item: Public) -> list[str]:
    """What is wrong with ``item``'s docstring, each naming it (empty: nothing)."""
    obj = item.obj.fget if isinstance(item.obj, property) else item.obj
    obj = obj.func if isinstance(obj, functools.cached_property) else obj
    doc = obj.__doc__
    if not doc or not doc.strip():
        return [f"{item}: no docstring"]
    found = sections(doc)
    text = found[""]
    if len(text) > 1 and text[1].strip():
        return [f"{item}: the summary is not one line (a blank line must follow it)"]
    if item.kind in ("property", "exception"):
        return []
    wrong = []
    wanted = signature_parameters(item)
    documented = documented_parameters(doc)
    wrong += [f"{item}: parameter {name!r} is not documented in its Parameters section"
              for name in wanted if name not in documented]
    wrong += [f"{item}: Parameters documents {name!r}, which is not in its signature"
              for name in documented if name not in wanted]
    if item.kind != "class" and returns_something(item) and "Returns" not in found and "Yields" not in found:
        wrong.append(f"{item}: returns something but has no Returns section")
    return wrong


def public_items() -> Iterator[Public]:
    """Every name of ``clusterspace.__all__`` and the public methods and properties of its classes."""
    for name in clusterspace.__all__:
        if name == "__version__":
            continue
        obj = getattr(clusterspace, name)
        if isinstance(obj, type) and issubclass(obj, BaseException):
            yield Public(name, obj, "exception")
        elif isinstance(obj, type):
            yield Public(name, obj, "class")
            for cls in obj.__mro__:
                if not cls.__module__.startswith("clusterspace"):
                    continue
                for attr, value in vars(cls).items():
                    if attr.startswith("_"):
                        continue
                    if isinstance(value, property | functools.cached_property):
                        yield Public(f"{name}.{attr}", value, "property")
                    elif inspect.isfunction(value) or isinstance(value, classmethod | staticmethod):
                        yield Public(f"{name}.{attr}", value, "method")
        else:
            yield Public(name, obj, "function")


def _fake(a: int, b: float) -> float:
    """Add two numbers (a deliberately broken docstring: ``b`` is missing).

    Parameters
    ----------
    a : int
        A number.

    Returns
    -------
    float
        ``a + b``.
    """
    return a + b


FAKE = Public("tests.docs._fake", _fake, "function")


@pytest.mark.parametrize("item", [*public_items(),
                                  pytest.param(FAKE, marks=pytest.mark.xfail(strict=True, reason="broken"))],
                         ids=str)
def test_public_docstring(item: Public) -> None:
    wrong = problems(item)
    assert not wrong, "\n".join(wrong)


def test_the_check_names_the_function_and_the_missing_parameter() -> None:
    assert problems(FAKE) == ["tests.docs._fake: parameter 'b' is not documented in its Parameters section"]
    extra = Public("extra", lambda a: a, "function")
    extra.obj.__doc__ = "One line.\n\nParameters\n----------\na : int\n    A.\nc : int\n    C.\n"
    assert problems(extra) == ["extra: Parameters documents 'c', which is not in its signature"]


def test_the_parser_reads_combined_and_starred_names() -> None:
    doc = """Summary.

    Parameters
    ----------
    x, y : float
        Coordinates (m).
    **channels : array_like
        More.

    Returns
    -------
    float
        Not a parameter.
    """
    assert documented_parameters(doc) == ["x", "y", "channels"]


def test_the_api_is_listed_in_the_architecture_page() -> None:
    from pathlib import Path

    page = (Path(__file__).resolve().parents[2] / "docs" / "architecture.md").read_text(encoding="utf-8")
    listed = page.split("## The public API", 1)[1].split("\n## ", 1)[0]
    missing = [name for name in clusterspace.__all__ if f"`{name}`" not in listed]
    assert not missing, f"docs/architecture.md's 'The public API' does not list {missing}"


# -- examples -----------------------------------------------------------------------------------------------

def _doctests() -> dict[str, doctest.DocTest]:
    finder = doctest.DocTestFinder()
    found: dict[str, doctest.DocTest] = {}
    for name in clusterspace.__all__:
        if name == "__version__":
            continue
        for test in finder.find(getattr(clusterspace, name), name=name, globs={}):
            if test.examples:
                found[test.name] = test
    return found


DOCTESTS = _doctests()


def test_the_main_docstrings_have_examples() -> None:
    missing = [name for name in EXAMPLES if name not in DOCTESTS]
    assert not missing, f"no Examples section (doctest) in {missing}"


@pytest.mark.parametrize("name", sorted(DOCTESTS))
def test_docstring_examples_run(name: str) -> None:
    out = io.StringIO()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    write: Callable[[str], object] = out.write
    result = runner.run(DOCTESTS[name], out=write, clear_globs=True)
    assert result.failed == 0, out.getvalue()


def test_mission_parameters_come_from_the_fields_specs() -> None:
    from clusterspace.parameters import field_spec, parameters_doc

    entries = sections(clusterspace.Mission.__doc__ or "")["Parameters"]
    duration = entries[entries.index("duration : float") + 1]
    assert field_spec(clusterspace.Mission, "duration").doc[:20].lower() in duration.lower()
    described = " ".join(line.strip() for line in entries[entries.index("duration : float") + 1:][:2])
    assert described.endswith("Unit: s.")

    @dataclasses.dataclass(frozen=True)
    class Undocumented:
        x: float = 0.0

    with pytest.raises(TypeError, match=r"Undocumented\.x has no spec"):
        parameters_doc(Undocumented)
    assert parameters_doc(Undocumented, x="a plain field").splitlines()[2:] == [
        "x : float, optional", "    A plain field. Default ``0.0``."]
