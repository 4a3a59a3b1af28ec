"""Only the simulation's judge, world, mock and experiment harness read the truth (issue 15).

The truth of the simulated workcell: the mock's true robot frames (dualgrasp/sim/robot_truth,
:class:`dualgrasp.ros.truth.TruthBuffer`), its sampled errors (dualgrasp/sim/robot_errors), the
world's truth (dualgrasp/sim/truth, .../truth_json) and the modules that hold the true robot and
world (dualgrasp.sim.errors, mock_robot, world, truth; dualgrasp.ros.truth, mock_baxter,
sim_world). The controllers and the pipeline must see only what a real robot gives them, so no
other module of src/ or scripts/ may name those topics or import those modules (directly or
through another module of the package), and the controller and perception modules are checked by
name as well.
"""
import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SRC = ROOT / "src" / "dualgrasp"
SCRIPTS = ROOT / "scripts"
sys.path.insert(0, str(ROOT / "test" / "unit" / "core"))
from test_layers import imports_of, module_name  # noqa: E402 (the layer test's import parser)

TRUTH_STRINGS = ("dualgrasp/sim/robot_truth", "dualgrasp/sim/robot_errors", "dualgrasp/sim/truth")
TRUTH_NAMES = ("TruthBuffer", "TRUTH_TOPIC", "ERRORS_TOPIC", "TrueRobot", "true_pose", "true_poses")
TRUTH_MODULES = ("sim.errors", "sim.mock_robot", "sim.world", "sim.truth", "ros.truth", "ros.mock_baxter",
                 "ros.sim_world")
#: the simulation's judge, world, mock and experiment harness: the only readers of the truth
ALLOWED = {
    "sim.errors", "sim.mock_robot", "sim.world", "sim.truth",     # the true robot and world themselves
    "sim.node_params",     # the world node's parameters (the world's grasp tolerances)
    "sim.world_timing",    # the true camera's clock (the robot clock of the error profile)
    "ros.truth", "ros.mock_baxter", "ros.sim_world",              # the mock, the world node and their channel
    "ros.trial_runner",    # the trial harness: grasp-point errors against the truth, the judge's verdict
    "sim.hand_eye_experiment",  # the simulated calibration bench: renders the true camera, scores against it
    "sim.arm_alignment_experiment",  # the arm alignment bench: renders the true arms, judges the grasp by them
    "sim.faults", "ros.fault_workcell",  # the fault campaign's judge (invariants from the true grippers and bar)
    "ros.fault_campaign",  # the fault campaign's harness (injects faults, asks that judge)
    "script:mock_baxter_node", "script:sim_world_node",
}
#: checked by name too: they must see only what a real robot would give them
PIPELINE = ["perception", "control", "robot", "ros.main_controller", "ros.aux_controller", "ros.target_localizer",
            "ros.marker_detector", "ros.control_io", "ros.grasp_client", "ros.conversions", "ros.localize_bag",
            "ros.depth_calibration", "ros.preflight", "script:main_controller_node", "script:aux_controller_node",
            "script:target_localizer_node", "script:marker_detector_node", "script:hand_detector_node",
            "script:grasp", "script:preflight", "script:localize_bag", "script:calibrate_depth",
            # the hand camera calibration runs on the real robot: it sees tf and images only (its rostest's
            # judge, test/rostest/hand_camera_calibration_check.py, reads the truth; tests are not guarded)
            "ros.hand_camera_calibration", "script:calibrate_hand_camera",
            # so does the arm alignment (its rostest's judge, test/rostest/arm_alignment_check.py, reads the truth)
            "ros.arm_alignment_calibration", "script:calibrate_arm_alignment"]


def _units():
    """{name: path}: every module of src/dualgrasp (dotted below dualgrasp) and every script."""
    units = {module_name(p, SRC): p for p in SRC.rglob("*.py")}
    units.update({f"script:{p.name}": p for p in SCRIPTS.iterdir() if p.is_file()})
    return units


UNITS = _units()


def _imports(name):
    """Modules below dualgrasp that ``name`` imports (dotted, without the package)."""
    path = UNITS[name]
    found = _script_imports(path) if name.startswith("script:") else imports_of(path, SRC)
    out = set()
    for _line, mod in found:
        if mod and mod.startswith("dualgrasp."):
            out.add(mod[len("dualgrasp."):])
    return out


def _script_imports(path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.lineno, node.module
            if node.module == "dualgrasp":
                for alias in node.names:
                    yield node.lineno, f"dualgrasp.{alias.name}"


def _resolve(mod):
    """A dotted import target to a known module (``from dualgrasp.sim import world`` -> sim.world)."""
    while mod and mod not in UNITS:
        mod = mod.rpartition(".")[0]
    return mod


def _direct_truth_uses(name):
    """What in ``name``'s code reads the truth: topic strings, names, truth module imports."""
    tree = ast.parse(UNITS[name].read_text(), str(UNITS[name]))
    uses = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            uses |= {f"topic {s}" for s in TRUTH_STRINGS if s in node.value}
        elif isinstance(node, ast.Name) and node.id in TRUTH_NAMES:
            uses.add(f"name {node.id}")
        elif isinstance(node, ast.Attribute) and node.attr in TRUTH_NAMES:
            uses.add(f"attribute .{node.attr}")
    for mod in _imports(name):
        target = mod if mod in TRUTH_MODULES else _resolve(mod)
        if target in TRUTH_MODULES or mod in TRUTH_MODULES:
            uses.add(f"import dualgrasp.{mod}")
    return uses


def _transitive_truth_uses(name, seen=None):
    """Truth uses of ``name`` and of every package module it imports, transitively."""
    seen = set() if seen is None else seen
    if name in seen:
        return set()
    seen.add(name)
    uses = {f"{name}: {u}" for u in _direct_truth_uses(name)}
    for mod in _imports(name):
        target = _resolve(mod)
        if target and target not in ALLOWED and target != name:
            uses |= _transitive_truth_uses(target, seen)
        elif target in ALLOWED:
            uses.add(f"{name}: imports dualgrasp.{target}")
    return uses


@pytest.mark.parametrize("name", sorted(UNITS))
def test_only_the_simulation_reads_the_truth(name):
    if name in ALLOWED:
        return
    uses = _direct_truth_uses(name)
    assert not uses, f"{name} reads the simulation's truth ({sorted(uses)}); only {sorted(ALLOWED)} may"


@pytest.mark.parametrize("prefix", PIPELINE)
def test_the_controllers_and_the_pipeline_never_reach_the_truth(prefix):
    names = [n for n in UNITS if n == prefix or n.startswith(prefix + ".")]
    assert names, f"no module {prefix}"
    for name in names:
        uses = _transitive_truth_uses(name)
        assert not uses, f"{name} reaches the truth: {sorted(uses)}"


def test_the_guard_finds_a_truth_reader():
    """The checks see what they must: the world node reads the truth channel, the harness the truth topic."""
    assert "name TruthBuffer" in _direct_truth_uses("ros.sim_world")
    assert "import dualgrasp.ros.truth" in _direct_truth_uses("ros.sim_world")
    assert any(u.startswith("topic dualgrasp/sim/truth") for u in _direct_truth_uses("ros.trial_runner"))
    assert "import dualgrasp.sim.world" in _direct_truth_uses("sim.truth")
