"""The architecture as checks on the source: the core never imports the ROS layer, the acoustics
are fed (never build a simulator), one drive loop, and the size limits of modules and classes."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CORE = ROOT / "rollnoise_core"
ROS = ROOT / "rollnoise_ros"
#: the modules that turn vibration into sound: fed with chunks or spectra
ACOUSTICS = ("microphone", "mictable", "soundpower", "passby", "radiation", "section2d", "cnossos")
MODULE_MAX, CLASS_MAX, NODE_CLASS_MAX = 700, 400, 300
#: the core's layers, bottom up (the module map of rollnoise_core/__init__.py): a module imports
#: only from its own layer and those below
LAYERS = {
    "base": "_moved validate fileio yamlio cache jitcache chunk stages spectra vectfit supports faultkernels "
    "kernels "
    "tablekernels",
    "model": "options damping wheel contact track train roughness defects supportfaults variability sensors "
    "scenario "
    "freqdomain decay "
    "radiation section2d",
    "engine": "greens railfit supportloop faultpoles faultengine couplingreach railengines contactinput "
    "seenwheels "
    "fixedsources trackside sensorreach "
    "outputstages span "
    "timedomain "
    "warmup",
    "fed by chunks": "soundpower passby mictable microphone cnossos rests monitoring voids scoring",
    "runs and tools": "runs paper sweep sweeprun runwriter manifest scenario_track scenario_file plots cli "
    "cli_acoustics",
}
#: the engine's driver: what the fed layer never imports
DRIVER = {"timedomain", "railengines", "warmup"}


def _sources(*dirs):
    for d in dirs:
        yield from sorted(p for p in d.rglob("*.py") if "build" not in p.parts)


def _imports(path: Path) -> set[str]:
    """Every module name an import statement of ``path`` names, relative ones resolved."""
    tree = ast.parse(path.read_text())
    pkg = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(parts + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def test_the_core_never_imports_the_ros_layer():
    bad = {
        str(p.relative_to(ROOT)): sorted(
            m for m in _imports(p) if m.split(".")[0] in ("rollnoise_ros", "rclpy")
        )
        for p in _sources(CORE)
    }
    assert {k: v for k, v in bad.items() if v} == {}


def _core_imports(path: Path) -> set[str]:
    """The core modules ``path`` imports (rollnoise_core.<module>), typing-only imports left out."""
    tree = ast.parse(path.read_text())
    skip = {
        id(n)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING"
        for n in ast.walk(node)
    }
    out = set()
    for node in ast.walk(tree):
        if id(node) in skip or not isinstance(node, ast.ImportFrom):
            continue
        mod = node.module or ""
        if node.level == 1 or mod.startswith("rollnoise_core"):
            rest = mod.removeprefix("rollnoise_core").lstrip(".") if node.level == 0 else mod
            out |= {rest.split(".")[0]} if rest else {a.name for a in node.names}
    return out


def test_every_core_module_has_a_layer_and_imports_only_downward():
    layer_of = {m: k for k, (_, names) in enumerate(LAYERS.items()) for m in names.split()}
    modules = {p.stem for p in CORE.glob("*.py")} - {"__init__"}
    assert modules - set(layer_of) == set(), "modules missing from the layer map"
    up = {}
    for m in sorted(modules):
        deps = {d for d in _core_imports(CORE / f"{m}.py") if d in layer_of}
        bad = sorted(d for d in deps if layer_of[d] > layer_of[m])
        if m in LAYERS["fed by chunks"].split():
            bad += sorted(deps & DRIVER)
        if bad:
            up[m] = bad
    assert up == {}


def test_the_acoustics_are_fed_and_never_build_a_simulator():
    for name in ACOUSTICS:
        path = CORE / f"{name}.py"
        assert not {m for m in _imports(path) if m.endswith("timedomain") or ".timedomain." in m}, name
        calls = [
            n
            for n in ast.walk(ast.parse(path.read_text()))
            if isinstance(n, ast.Call) and getattr(n.func, "id", getattr(n.func, "attr", "")) == "Simulator"
        ]
        assert calls == [], f"{name}: constructs a Simulator"


def test_one_drive_loop():
    """Only the simulator steps its engine and takes its stages' output (``_step``,
    ``_take_streams``, ``_take_events``, and the deprecated public names); everyone else calls
    Simulator.advance or Simulator.spans."""
    taking = {"_take_streams", "_take_events", "take_streams", "take_events"}

    def is_simulator(node) -> bool:  # sim.x, near.x, self.sim.x, self.far.sim.x ...
        name = node.id if isinstance(node, ast.Name) else getattr(node, "attr", "")
        return name in ("sim", "near", "far", "simulator")

    users = set()
    for p in _sources(CORE, ROS, ROOT / "benchmarks", ROOT / "tests", ROOT / "docs"):
        if p.name in ("test_structure.py", "timedomain.py"):  # the definitions; the deprecation test
            continue
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.Attribute) and (
                n.attr in taking or (n.attr in ("step", "_step") and is_simulator(n.value))
            ):
                users.add(f"{p.relative_to(ROOT)}: {n.attr}")
    assert users == set()


@pytest.mark.parametrize("tree", [CORE, ROS, ROOT / "benchmarks"], ids=lambda p: p.name)
def test_module_and_class_sizes(tree):
    too_long, classes = {}, {}
    for p in _sources(tree):
        text = p.read_text()
        n = text.count("\n")
        if n > MODULE_MAX:
            too_long[str(p.relative_to(ROOT))] = n
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef):
                size = node.end_lineno - node.lineno + 1
                limit = NODE_CLASS_MAX if "nodes" in p.parts else CLASS_MAX
                if size > limit:
                    classes[f"{p.relative_to(ROOT)}:{node.name}"] = size
    assert too_long == {} and classes == {}


def test_front_door_is_lazy_and_complete():
    """``import rollnoise_core`` loads neither numba nor the engine; the front-door names are the
    objects of their modules."""
    code = (
        "import sys, rollnoise_core as rc\n"
        "print('numba' in sys.modules, 'rollnoise_core.timedomain' in sys.modules)\n"
        "from rollnoise_core import Simulator, Span, Chunk, Scenario, predict\n"
        "from rollnoise_core import timedomain, span, chunk, scenario, freqdomain\n"
        "print(Simulator is timedomain.Simulator and Span is span.Span and Chunk is chunk.Chunk"
        " and Scenario is scenario.Scenario and predict is freqdomain.predict)\n"
        "try:\n    rc.Nonexistent\nexcept AttributeError as e:\n    print('AttributeError', e)\n"
    )
    out = subprocess.run(
        [sys.executable, "-P", "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.splitlines() == [
        "False False",
        "True",
        "AttributeError module 'rollnoise_core' has no attribute 'Nonexistent'",
    ]


def test_old_paths_warn_and_still_work():
    """Moved names and the old stepping API work for one release, with a DeprecationWarning."""
    import numpy as np

    from rollnoise_core import microphone, mictable, runs, soundpower
    from rollnoise_core.scenario import case
    from rollnoise_core.timedomain import Simulator

    for mod, name, new in (
        (microphone, "MicrophoneStream", runs),
        (microphone, "record_passby", runs),
        (microphone, "rows_spectrum", mictable),
        (soundpower, "td_velocity_bands", runs),
    ):
        with pytest.warns(DeprecationWarning, match=f"{name} moved to {new.__name__}.{name}"):
            assert getattr(mod, name) is getattr(new, name)
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        microphone.nothing  # noqa: B018
    old, new_ = Simulator(case("stiff-300"), seed=3), Simulator(case("stiff-300"), seed=3)  # common tables
    with pytest.warns(DeprecationWarning, match="Simulator.step is deprecated"):
        a = old.step(700)
    with pytest.warns(DeprecationWarning, match="take_events is deprecated"):
        assert old.take_events() == []
    assert np.array_equal(a.data, new_.advance(700).chunk.data)


def test_child_pythons_run_the_installed_code():
    """Every ``[sys.executable, "-m" | "-c", ...]`` in the tests and benchmarks passes ``-P``: from
    the checkout's root, ``-m`` and ``-c`` put the working directory first on sys.path, so the
    child imported the checkout's sources instead of the installed package and, in a fresh
    clone, compiled its kernels anew (the fuzz's simulator took 43 s to start there)."""
    bare = []
    for path in _sources(ROOT / "tests", ROOT / "benchmarks"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.List | ast.Tuple) and len(node.elts) >= 2:
                first, second = node.elts[:2]
                if (
                    ast.unparse(first) == "sys.executable"
                    and isinstance(second, ast.Constant)
                    and second.value in ("-m", "-c")
                ):
                    bare.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not bare, bare
