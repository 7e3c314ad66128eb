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


def test_documented_parameters_of_public_functions() -> None:
    """A function with a numpydoc 'Parameters' section names every parameter in it."""
    problems = []
    for name in MODULES:
        module = importlib.import_module(name)
        for attr in module.__all__:
            obj = getattr(module, attr)
            if not inspect.isfunction(obj):
                continue
            doc = inspect.getdoc(obj) or ""
            if "Parameters\n----------" not in doc:
                continue
            section = doc.split("Parameters\n----------", 1)[1].split("\n\n", 1)[0]
            documented = set(re.findall(r"^(\w+(?:, \w+)*) :", section, flags=re.M))
            names = {n for group in documented for n in group.split(", ")}
            for param in inspect.signature(obj).parameters:
                if param not in names:
                    problems.append(f"{name}.{attr}({param})")
    assert not problems, problems
