"""Every public object has a docstring; every module declares __all__ (style rule 1)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import flexantenna

MODULES = sorted(m.name for m in pkgutil.walk_packages(flexantenna.__path__, prefix="flexantenna."))


def test_every_module_declares_all() -> None:
    for name in MODULES:
        module = importlib.import_module(name)
        assert hasattr(module, "__all__"), name


def test_public_objects_are_documented() -> None:
    missing = []
    for name in MODULES:
        module = importlib.import_module(name)
        for attr in module.__all__:
            obj = getattr(module, attr)
            if (inspect.isfunction(obj) or inspect.isclass(obj)) and not inspect.getdoc(obj):
                missing.append(f"{name}.{attr}")
    assert not missing, missing


def _callables(module_name: str) -> list[tuple[str, object]]:
    """The public functions of a module and the public methods of its public classes."""
    module = importlib.import_module(module_name)
    out: list[tuple[str, object]] = []
    for attr in module.__all__:
        obj = getattr(module, attr)
        if inspect.isfunction(obj) and obj.__module__ == module_name:
            out.append((f"{module_name}.{attr}", obj))
        elif inspect.isclass(obj) and obj.__module__ == module_name:
            for meth_name, meth in vars(obj).items():
                if meth_name.startswith("_"):
                    continue
                if isinstance(meth, classmethod | staticmethod):
                    meth = meth.__func__
                if inspect.isfunction(meth):
                    out.append((f"{module_name}.{attr}.{meth_name}", meth))
    return out


def _parameters(func: object) -> list[str]:
    names = list(inspect.signature(func).parameters)  # type: ignore[arg-type]
    return [n for n in names if n not in ("self", "cls")]


def test_documented_parameters_of_public_functions_and_methods() -> None:
    """Every public function and method with two or more parameters has a numpydoc
    'Parameters' section, and it names every parameter (a shorter one that has the section
    is checked too)."""
    problems = []
    for name in MODULES:
        for qualname, func in _callables(name):
            params = _parameters(func)
            doc = inspect.getdoc(func) or ""
            has_section = "Parameters\n----------" in doc
            if not has_section:
                if len(params) >= 2:
                    problems.append(f"{qualname}: no Parameters section")
                continue
            section = doc.split("Parameters\n----------", 1)[1].split("\n\n", 1)[0]
            documented = set(re.findall(r"^(\w+(?:, \w+)*) :", section, flags=re.M))
            documented |= set(re.findall(r"^(\w+(?:, \w+)*)$", section, flags=re.M))
            names = {n for group in documented for n in group.split(", ")}
            problems += [f"{qualname}({p})" for p in params if p not in names]
    assert not problems, problems
