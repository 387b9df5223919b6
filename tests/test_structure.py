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
    ``_take_streams``, ``_take_events``); everyone else calls Simulator.advance or .spans."""
    names = {"_step", "_take_streams", "_take_events", "take_streams", "take_events"}
    users = set()
    for p in _sources(CORE, ROS, ROOT / "benchmarks", ROOT / "tests", ROOT / "docs"):
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.Attribute) and n.attr in names:
                users.add(str(p.relative_to(ROOT)))
            if isinstance(n, ast.Attribute) and n.attr == "step" and getattr(n.value, "id", "") == "sim":
                users.add(str(p.relative_to(ROOT)))
    assert users == {"rollnoise_core/timedomain.py"}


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
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines() == [
        "False False",
        "True",
        "AttributeError module 'rollnoise_core' has no attribute 'Nonexistent'",
    ]
