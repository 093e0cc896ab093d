"""Solving: perceive -> initial state -> plan -> validated plan -> behaviour tree -> tick -> judge.

When an action's effects are not seen after it ran (a missed grasp, a jam, a part knocked away), its
subtree fails; the cell is perceived again and a new plan is made from what is actually there, a
bounded number of times. Success is what the simulator shows at the end, not what the tree believes.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

from py_trees.common import Status

from app.cell import Cell
from app.executor import CellExecutor
from app.faults import FaultInjector
from app.inspection import inspect, needs_inspection
from app.judge import truth_state
from domains.atoms import Atom, VocabularyError, format_state
from domains.buttons.predicates import vocabulary
from domains.learn import LearnedAction
from domains.planner import plan
from perception.plugin import Perception
from perception.scene import SceneManager
from skills.trees import ascii_tree, plan_tree, render_png, setup_tree, tick_to_end

DEFAULT_MAX_REPLANS = 3


@dataclass
class SolveReport:
    success: bool
    status: str  # "success", "unsolvable", "failed", "invalid-plan", "ambiguous"
    goals: list[str]
    plan: list[str]
    plans: list[list[str]]
    replans: int
    initial_state: list[str]
    final_state: list[str]  # as perceived at the end
    truth_state: list[str]  # simulator truth at the end
    goals_in_truth: dict[str, bool]
    perception: str
    planner: str
    planner_note: str
    plan_seconds: list[float]
    wall_seconds: float
    sim_seconds: float
    perceptions: int
    log: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    faults: list[dict] = field(default_factory=list)
    tree: str = ""
    # learned perception's table frame (from the markers) against simulator truth, judged by the supervisor
    table_error: dict | None = None
    # the tree ended in success: every action's effects were perceived. With `success` false, perception
    # believed what the simulator does not show (the one failure the loop cannot notice itself)
    believed: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


class JudgedLog(list):
    """The tree's log, annotated by the supervisor with what simulator truth says after each effects
    check. The tree never reads these annotations; benchmarks do, to score each action honestly."""

    def __init__(self, cell: Cell):
        super().__init__()
        self.cell = cell

    def append(self, entry: dict) -> None:
        if ": " in entry.get("node", "") and entry["node"].split(" ", 1)[1].startswith("effects:"):
            truth = truth_state(self.cell)
            entry["truth"] = set(entry.get("atoms", [])) <= {str(a) for a in truth} and not (
                set(entry.get("absent", [])) & {str(a) for a in truth}
            )
        super().append(entry)


def _first_references(actions: dict[str, LearnedAction], steps) -> dict[int, str]:
    """Plan index -> the object the action's first move is taught against (what a fault aims at)."""
    out = {}
    for i, step in enumerate(steps, start=1):
        bindings = actions[step.action].schema.bindings(step.args)
        for s in actions[step.action].steps:
            ref = getattr(s, "ref", None)
            if ref is not None:
                out[i] = bindings.get(ref, ref)
                break
    return out


def _table_error(cell: Cell, perception: Perception) -> dict | None:
    """How far the camera-to-table transform the plugin last used is from truth: at the marker and at
    a point of the workspace centre (where a part seen exactly would be placed, through the marker's
    calibration as the robot is told it)."""
    seen = getattr(perception, "last", {}).get("marker_camera")
    if seen is None:
        return None
    import numpy as np

    from domains import pose as P

    truth = np.linalg.inv(cell.camera_pose) @ cell.marker_pose()
    shift, turn = P.error(seen, truth)
    centre = np.array([*cell.scene.table_centre, 0.0, 1.0])
    believed = cell.calibrated_marker_pose() @ np.linalg.inv(seen) @ np.linalg.inv(cell.camera_pose) @ centre
    return {
        "marker_mm": round(shift * 1000, 3),
        "marker_deg": round(float(np.degrees(turn)), 3),
        "at_table_centre_mm": round(float(np.linalg.norm(believed[:3] - centre[:3]) * 1000), 3),
        "markers_declared": 1 + len(cell.scene.extra_markers),
    }


def parse_goals(texts: list[str], objects: list[str]) -> list[Atom]:
    """Goal strings against the scene's vocabulary; any error is one line listing what is known."""
    if not texts:
        raise VocabularyError("no goal given; e.g. --goal 'is_button_in_slot(red_button, board3_slot2)'")
    vocab = vocabulary(objects)
    return [vocab.parse(t) for t in texts]


def solve(
    cell: Cell,
    actions: list[LearnedAction],
    goals: list[Atom],
    perception: Perception,
    planner: str = "pyperplan",
    max_replans: int = DEFAULT_MAX_REPLANS,
    scene_manager: SceneManager | None = None,
    tree_png: str | None = None,
    faults: FaultInjector | None = None,
    recorder=None,
) -> SolveReport:
    """`recorder` (an app.episode.EpisodeRecorder) sees every perception and every finished tree."""
    t0 = time.perf_counter()
    sim0 = cell.sim_time
    vocab = vocabulary(cell.scene.object_names)
    by_name = {a.schema.name: a for a in actions}
    schemas = [a.schema for a in actions]
    executor = CellExecutor(cell, perception, scene_manager or SceneManager(cell.scene.object_names), faults)
    if recorder is not None:
        executor.on_perceive = recorder.perceived
    log = JudgedLog(cell)
    plans: list[list[str]] = []
    plan_seconds: list[float] = []
    initial = executor.perceive()
    status, note, tree_text, replans = "failed", "", "", 0
    for attempt in range(max_replans + 1):
        state = executor.perceive()
        wanted = needs_inspection(goals, executor.detections, cell.scene.object_names, executor.believed_held)
        if wanted is not None:  # a goal names a look-alike perception cannot tell apart: look closer
            seen = inspect(executor, by_name, wanted, log)
            if seen == "ambiguous":
                status = "ambiguous"
                break
            if seen not in ("confirmed", "other"):
                log.append({"node": "inspect", "status": "FAILURE", "detail": seen})
            executor._fresh = False
            state = executor.perceive()
        result = plan(schemas, vocab, state, goals, planner)
        note = result.note
        plan_seconds.append(result.seconds)
        if not result.solved:
            status = "unsolvable"
            stray = executor.scene.unlocated(executor.detections, executor.believed_held)
            why = f"; not pickable by the taught skills (on its side or off the table): {', '.join(stray)}"
            detail = f"no plan reaches {', '.join(map(str, goals))} from the perceived state"
            log.append({"node": "planner", "status": "FAILURE", "detail": detail + (why if stray else "")})
            break
        if not result.validated:
            status = "invalid-plan"
            break
        plans.append([str(s) for s in result.steps])
        log.append({"node": "planner", "status": "SUCCESS", "detail": f"attempt {attempt + 1}: {plans[-1]}"})
        executor.references = _first_references(by_name, result.steps)
        executor._started = set()
        root = plan_tree(by_name, result.steps)
        setup_tree(root, executor, log)
        outcome = tick_to_end(root)
        tree_text = ascii_tree(root)
        if tree_png:
            render_png(root, tree_png)
        if recorder is not None:
            recorder.tree(root, attempt + 1)
        if outcome == Status.SUCCESS:
            status = "success"
            break
        if faults is not None:  # STEP counts the first plan's actions: nothing fires after a re-plan
            faults.active = False
        if attempt < max_replans:
            replans += 1
            executor._fresh = False
    executor.go_to_perceive_pose()  # home, out of the workspace, collision-checked like every move
    cell.wait(1.0)  # judge a settled world: one second after the last release and retreat
    executor._fresh = False
    final = executor.perceive()
    truth = truth_state(cell)
    in_truth = {str(g): g in truth for g in goals}
    believed = status == "success"
    success = believed and all(in_truth.values())
    if believed and not success:
        status = "failed"  # the tree believed it; the simulator does not show it
    report = SolveReport(
        table_error=_table_error(cell, perception),
        success=success,
        status=status,
        goals=[str(g) for g in goals],
        plan=plans[0] if plans else [],
        plans=plans,
        replans=replans,
        initial_state=format_state(initial),
        final_state=format_state(final),
        truth_state=format_state(truth),
        goals_in_truth=in_truth,
        perception=perception.name,
        planner=planner,
        planner_note=note,
        plan_seconds=plan_seconds,
        wall_seconds=time.perf_counter() - t0,
        sim_seconds=cell.sim_time - sim0,
        perceptions=executor.perceptions,
        log=list(log),
        events=executor.events,
        faults=faults.report() if faults is not None else [],
        tree=tree_text,
        believed=believed,
    )
    if recorder is not None:
        recorder.finish(report)
    return report
