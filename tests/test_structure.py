"""The package's shape (issue R): small files, and what `import flexantenna` gives and leaves."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import flexantenna

MAX_LINES = 450  # issue R acceptance: no source file over 450 lines
SRC = Path(flexantenna.__file__).parent


def test_no_source_file_is_over_the_limit() -> None:
    sizes = {p.relative_to(SRC): len(p.read_text().splitlines()) for p in SRC.rglob("*.py")}
    assert len(sizes) > 50  # the walk found the package
    over = {str(p): n for p, n in sizes.items() if n > MAX_LINES}
    assert not over, over


def _python(code: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    return proc.stdout.strip()


def test_the_public_api_is_importable_by_name() -> None:
    out = _python(
        "import flexantenna as fa\n"
        "names = [n for n in fa.__all__ if n != '__version__']\n"
        "print(all(callable(getattr(fa, n)) or isinstance(getattr(fa, n), type) for n in names))"
    )
    assert out == "True"
    for name in ("SystemParams", "load_params", "fit_layout", "contact_transfer",
                 "design_force_pi", "DigitalTwin", "place_cylinder", "Supervisor", "Scenario",
                 "run_scenario", "load_campaign", "run_campaign", "reproduce"):  # fmt: skip
        assert name in flexantenna.__all__


def test_importing_flexantenna_keeps_the_chosen_matplotlib_backend() -> None:
    out = _python(
        "import matplotlib\n"
        "matplotlib.use('template')\n"
        "import flexantenna, flexantenna.plots, flexantenna.reports\n"
        "import flexantenna as fa\n"
        "fa.run_scenario, fa.write_run\n"
        "print(matplotlib.get_backend())"
    )
    assert out == "template"


def test_a_bare_import_loads_neither_the_twin_nor_matplotlib() -> None:
    out = _python(
        "import sys, flexantenna\n"
        "print(sorted(m for m in ('matplotlib', 'flexantenna.twin', 'pyarrow', 'control')"
        " if m in sys.modules))"
    )
    assert out == "[]"


def test_sympy_is_only_loaded_by_the_symbolic_proof() -> None:
    # The experiment and the whole design package import without sympy; only
    # design.symbolic_proof (the Routh proof) loads it, when it is called.
    out = _python(
        "import sys\n"
        "import flexantenna.experiments.run, flexantenna.design, flexantenna.cli\n"
        "print('sympy' in sys.modules)"
    )
    assert out == "False"


def test_the_run_path_does_not_execute_the_control_design_packages() -> None:
    """A run (on the twin, on a served twin or a rig) builds its inner loops and supervisor
    without executing python-control or ``scipy.signal``, which only design and analysis
    need: they are most of a command's start-up."""
    out = _python(
        "import sys, types\n"
        "import flexantenna.cli, flexantenna.experiments.run, flexantenna.experiments.hil_run\n"
        "from flexantenna.control import DiscreteInnerLoop\n"
        "from flexantenna.design import design_inner_loop\n"
        "from flexantenna.params import SystemParams\n"
        "p = SystemParams().robot\n"
        "loop = DiscreteInnerLoop(design_inner_loop(p.azimuth, p.control), 1e-3)\n"
        "ran = type(sys.modules.get('control')) is types.ModuleType\n"
        "print(ran, 'scipy.signal' in sys.modules, 'scipy.stats' in sys.modules)"
    )
    assert out == "False False False"
