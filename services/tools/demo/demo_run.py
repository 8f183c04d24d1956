"""`pushlab demo`: the whole thesis loop as cooperating processes. The launcher runs the demo's lab (every
service a process) on one thread; this driver, a bus client like any other, takes it through exploring (the
explorer writes the dataset), learning (analytic, B0, N2 trained here; the learner announces them, the planner
loads N2), planning and executing (the wall put on the table, the box put at the start, multi-step MPC with the
chained strategy through `planner/execute`, then the same first plan open loop), and stops the lab. A service
that crashes is restarted by the launcher; the driver counts the restarts and waits for it to come back."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from lab_config import LabConfig
from protocols import push_dataset, topics
from protocols.bus import Bus, BusError
from protocols.messages import (
    ExecuteReply,
    ExecuteRequest,
    ExecutionProgress,
    LearningProgress,
    LocalizeRequest,
    LogEvent,
    ObjectPose,
    ObstaclesPlacement,
    Plan,
    PushRequest,
    ResetObjectRequest,
    SE2Pose,
)
from services.runtime.bounded_wait import wait_until
from services.runtime.lab_access import lab_client
from services.runtime.lab_secrets import OPERATOR_ROLE
from services.runtime.lab_watch import ServiceStatusWatch
from services.tools.demo.demo_lab import GOAL_POSE, START_POSE, DemoPaths, DemoSize
from services.tools.demo.demo_training import TrainedModels, measure_demo_floor, train_demo_models

STARTUP_TIMEOUT_S = 120.0
EXPLORE_S_PER_PUSH = 3.0  # the longest a push may take on average before the demo gives up (it takes ~0.3 s)
T = TypeVar("T")


class DemoError(RuntimeError):
    pass


@dataclass
class DemoOutcome:
    started_s: float = field(default_factory=time.monotonic)
    phase_s: dict[str, float] = field(default_factory=dict)
    explored: int = 0
    explore_s: float = 0.0
    #: every version the learner trained online while the lab explored (its live learning curve)
    learning: list[LearningProgress] = field(default_factory=list)
    exploration_stop: str = ""  # why exploring ended before the cap: the explorer's stop note; "" at the cap
    explore_cap: int = 0  # the pushes exploring would stop at without the rule
    models: TrainedModels | None = None
    mpc: ExecuteReply | None = None
    mpc_truth: SE2Pose | None = None  # the sim's ground truth after the execution (evaluation only)
    mpc_plans: list[Plan] = field(default_factory=list)
    open_loop: list[SE2Pose] = field(default_factory=list)  # localised after each push of the first plan
    open_loop_truth: SE2Pose | None = None  # the sim's ground truth after the last of them
    open_loop_reason: str = ""
    restarts: dict[str, int] = field(default_factory=dict)
    error: str = ""


class DemoWatch(ServiceStatusWatch):
    """What the driver hears from the lab: service states and restarts, events, plans, execution progress."""

    def __init__(self, bus: Bus) -> None:
        super().__init__(bus)
        self.events: list[LogEvent] = []
        self.plans: list[Plan] = []
        self.progress: list[ExecutionProgress] = []
        self.learning: list[LearningProgress] = []
        self.truths = 0  # ground-truth poses heard (the sim's evaluation key)
        self.truth: SE2Pose | None = None
        bus.subscribe(topics.EVENT, lambda m, k: self._keep(self.events.append, m))
        bus.subscribe(topics.GROUND_TRUTH_POSE, lambda m, k: self._keep(self._truth, m))
        bus.subscribe(topics.PLAN, lambda m, k: self._keep(self.plans.append, m))
        bus.subscribe(topics.EXECUTION_PROGRESS, lambda m, k: self._keep(self.progress.append, m))
        bus.subscribe(topics.LEARNER_PROGRESS, lambda m, k: self._keep(self.learning.append, m))

    def _keep(self, add: Callable[..., None], *args: object) -> None:
        with self.lock:
            add(*args)

    def _truth(self, pose: ObjectPose) -> None:
        self.truth = pose.pose
        self.truths += 1

    def fresh_truth(self, stop: threading.Event, timeout_s: float = 10.0) -> SE2Pose | None:
        """The sim's ground truth taken after this call (two poses later: one may have been in flight); None if
        the sim says nothing within the timeout (a lab without a sim: the truth is not known)."""
        with self.lock:
            seen = self.truths
        try:
            _wait("the sim's ground truth", lambda: self.truths >= seen + 2, timeout_s, stop)
        except DemoError:
            return None
        with self.lock:
            return self.truth

    def states(self) -> str:
        with self.lock:
            return " ".join(f"{s}:{st.state[:3]}" for s, st in sorted(self.statuses.items()) if st.state != "running")


def _wait(what: str, ready: Callable[[], bool], timeout_s: float, stop: threading.Event) -> None:
    wait_until(ready, timeout_s, what, period_s=0.2, stop=stop, error=DemoError)


def _retrying(what: str, call: Callable[[], T], watch: DemoWatch, services: list[str], stop: threading.Event) -> T:
    """A bus call that may meet a restarting service: once more after the lab is whole again."""
    try:
        return call()
    except BusError as exc:
        first = exc
    _wait(f"{what} ({first}): the lab running again", lambda: watch.running(services), 60.0, stop)
    try:
        return call()
    except BusError as exc:
        raise DemoError(f"{what}: {exc}") from None


class DemoDriver:
    def __init__(self, lab: LabConfig, base: LabConfig, paths: DemoPaths, size: DemoSize, console: Console) -> None:
        self.lab, self.base, self.paths, self.size, self.console = lab, base, paths, size, console
        self.outcome = DemoOutcome()
        self.services = lab.enabled_services()

    @property
    def _max_pushes(self) -> int:
        """The planner's limit on one execution's pushes (`[services.planner].max_pushes_count`)."""
        return int(self.lab.services["planner"].max_pushes_count)  # type: ignore[attr-defined]

    def run(self, stop: threading.Event) -> None:
        bus = lab_client(self.lab, "demo", OPERATOR_ROLE)
        try:
            bus.open(retry_for_s=30)
            with bus:
                watch = DemoWatch(bus)
                try:
                    self._phases(bus, watch, stop)
                finally:
                    with watch.lock:  # every online version heard, those finished after exploring ended too
                        self.outcome.learning = list(watch.learning)
                self.outcome.restarts = watch.restarts()
        except (DemoError, BusError, ValueError, OSError) as exc:
            self.outcome.error = str(exc)
        finally:
            stop.set()

    def _phase(self, name: str, started: float) -> None:
        self.outcome.phase_s[name] = time.monotonic() - started

    def _phases(self, bus: Bus, watch: DemoWatch, stop: threading.Event) -> None:
        t = time.monotonic()
        with self.console.status("starting the lab: " + ", ".join(self.services)):
            _wait("every service running", lambda: watch.running(self.services), STARTUP_TIMEOUT_S, stop)
        self._phase("start", t)
        t = time.monotonic()
        self._explore(watch, stop)
        self._phase("explore", t)
        t = time.monotonic()
        self.console.print("[bold]learning[/]: analytic, B0, N2 on the explored pushes (thesis 3.3)")
        models = train_demo_models(self.paths.dataset, self.paths.models, self.size, self.console)
        measure_demo_floor(self.base, self.size, models, self.console)
        self.outcome.models = models
        self._phase("learn", t)
        t = time.monotonic()
        n2 = models.folders["N2"].name
        _wait("the planner loading N2", lambda: self._loaded(watch, n2), 60.0, stop)
        self._execute(bus, watch, stop)
        self._phase("plan", t)

    # --- explore ---------------------------------------------------------------------------------------------
    def _explore(self, watch: DemoWatch, stop: threading.Event) -> None:
        from services.tools.exploration.exploration_run import DatasetProgress

        wanted = self.outcome.explore_cap = self.size.pushes
        counts = DatasetProgress(self.paths.dataset)
        deadline = time.monotonic() + 60 + EXPLORE_S_PER_PUSH * wanted
        first: tuple[float, int] | None = None
        with Progress(
            TextColumn("[bold]exploring[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[note]}"),
            TimeElapsedColumn(), console=self.console,
        ) as progress:  # fmt: skip
            task = progress.add_task("pushes", total=wanted, note="")
            n = 0
            while n < wanted and not self.outcome.exploration_stop:
                if stop.is_set():
                    raise DemoError("stopped while exploring")
                if time.monotonic() > deadline:
                    raise DemoError(
                        f"exploring: {n} of {wanted} pushes after {deadline - self.outcome.started_s:.0f} s"
                    )
                have = (self.paths.dataset / push_dataset.CARD_FILE).exists()
                n = counts.counts().get("samples", 0) if have else 0
                now = time.monotonic()
                if n and first is None:
                    first = (now, n)
                rate = (n - first[1]) * 3600 / (now - first[0]) if first and now > first[0] + 1 else 0.0
                restarts = watch.restarts()
                note = f"{rate:,.0f}/h" + (f" restarts {restarts}" if restarts else "") + f" {watch.states()}"
                progress.update(task, completed=n, note=note + self._learning_note(watch))
                # the explorer ends early when the learner's stopping rule holds (stop_when_learned): its note
                self.outcome.exploration_stop = push_dataset.read_stop_note(self.paths.dataset, self.robot_id) or ""
                stop.wait(0.5)
        self.outcome.explored = n
        if first is not None:
            self.outcome.explore_s = time.monotonic() - first[0]
            self.outcome.phase_s["explore_steady_pushes"] = float(n - first[1])
        push_dataset.refresh_card_counts(self.paths.dataset)

    @property
    def robot_id(self) -> str:
        return str(getattr(self.lab.services.get("explorer"), "robot_id", "r0"))

    @staticmethod
    def _learning_note(watch: DemoWatch) -> str:
        with watch.lock:
            last = watch.learning[-1] if watch.learning else None
        if last is None:
            return ""
        return f" model v{len(watch.learning)} at {last.pushes_seen}: {1000 * last.best_validation_se2_m:.1f} mm"

    # --- plan and execute ------------------------------------------------------------------------------------
    @staticmethod
    def _loaded(watch: DemoWatch, model_id: str) -> bool:
        with watch.lock:
            return any(
                e.service == "planner" and e.event == "model_loaded" and model_id in e.message for e in watch.events
            )

    def _put_box(self, bus: Bus, watch: DemoWatch, stop: threading.Event) -> None:
        request = ResetObjectRequest(pose=SE2Pose.of(*START_POSE), reason="demo: the box to the start")
        _retrying("put the box at the start", lambda: bus.query(topics.RESET_OBJECT, request, timeout_s=10), watch,
                  self.services, stop)  # fmt: skip

    def _execute(self, bus: Bus, watch: DemoWatch, stop: threading.Event) -> None:
        placed = _retrying(
            "put the wall on the table",
            lambda: bus.query(topics.PLACE_OBSTACLES, ObstaclesPlacement(on_table=True), timeout_s=10),
            watch, self.services, stop,
        )  # fmt: skip
        if not placed.on_table:
            raise DemoError("the sim did not put the wall on the table")
        self._put_box(bus, watch, stop)
        reply = self._mpc(bus, watch, stop, "demo-mpc")
        if reply is None:  # the planner died mid-execution: it is back (the launcher), go on from where the box is
            self.outcome.error = ""
            reply = self._mpc(bus, watch, stop, "demo-mpc-again")
        if reply is None:
            raise DemoError(self.outcome.error or "no reply from planner/execute")
        self.outcome.mpc = reply
        self.outcome.mpc_truth = watch.fresh_truth(stop)
        with watch.lock:
            self.outcome.mpc_plans = [p for p in watch.plans if p.plan_id.startswith(f"{reply.request_id}-plan")]
        if self.outcome.mpc_plans:
            try:
                self._open_loop(bus, watch, stop, self.outcome.mpc_plans[0])
            except BusError as exc:  # a service restarting: the comparison is cut short, said so on the page
                self.outcome.open_loop_reason = f"stopped: {exc}"

    def _mpc(self, bus: Bus, watch: DemoWatch, stop: threading.Event, request_id: str) -> ExecuteReply | None:
        """One multi-step MPC execution through `planner/execute`, its progress as a bar; None if the query
        failed (the reason in outcome.error)."""
        _wait("the planner running", lambda: watch.running(["planner"]), 60.0, stop)
        request = ExecuteRequest(
            request_id=request_id, goal=SE2Pose.of(*GOAL_POSE), executor="multi_step", strategy="chained"
        )
        limit = self._max_pushes
        with Progress(
            TextColumn("[bold]multi-step MPC[/] {task.fields[state]}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[note]}"), TimeElapsedColumn(), console=self.console,
        ) as progress:  # fmt: skip
            task = progress.add_task("pushes", total=limit, state="", note="")
            result: list[ExecuteReply] = []
            done = threading.Event()

            def call() -> None:
                try:
                    result.append(bus.query(topics.EXECUTE_PLAN, request, timeout_s=900))
                except BusError as exc:
                    self.outcome.error = f"execute: {exc}"
                finally:
                    done.set()

            threading.Thread(target=call, daemon=True).start()
            while not done.wait(0.3):
                with watch.lock:
                    last = next((p for p in reversed(watch.progress) if p.request_id == request.request_id), None)
                if last is not None:
                    d = f"distance {last.distance_to_goal:.3f}" if last.distance_to_goal is not None else ""
                    progress.update(
                        task, completed=last.pushes_count, state=last.state, note=f"{last.plans_count} plans {d}"
                    )
                if stop.is_set():
                    raise DemoError("stopped while executing")
            if result:
                r = result[0]
                state = "reached" if r.reached else "not reached"
                progress.update(task, completed=r.pushes_count, state=state, note=f"{r.plans_count} plans")
        return result[0] if result else None

    def _open_loop(self, bus: Bus, watch: DemoWatch, stop: threading.Event, plan: Plan) -> None:
        """The MPC's first plan once more from the start, every push made without replanning (each placed on the
        box as the camera sees it, as any push is): where open loop takes the box (thesis figure 5.13)."""
        self._put_box(bus, watch, stop)
        localize = LocalizeRequest(settle_timeout_s=10)
        pose = bus.query(topics.LOCALIZE, localize, timeout_s=15).pose
        self.outcome.open_loop = [pose]
        pushes = plan.pushes[: self._max_pushes]  # an execution's limit, open loop as closed
        if len(pushes) < len(plan.pushes):
            self.outcome.open_loop_reason = f"the first {len(pushes)} of the plan's {len(plan.pushes)} pushes (limit)"
        with Progress(TextColumn("[bold]open loop[/]"), BarColumn(), MofNCompleteColumn(), console=self.console) as bar:
            task = bar.add_task("pushes", total=len(pushes))
            for i, push in enumerate(pushes):
                if stop.is_set():
                    return
                reply = bus.query(
                    topics.EXECUTE_PUSH,
                    PushRequest(request_id=f"demo-open-{i}", object_pose=pose, push=push),
                    timeout_s=120,
                )
                if not reply.ok:
                    self.outcome.open_loop_reason = f"push {i + 1} refused: {reply.reason}"
                    break
                pose = bus.query(topics.LOCALIZE, localize, timeout_s=15).pose
                self.outcome.open_loop.append(pose)
                bar.advance(task)
        self.outcome.open_loop_truth = watch.fresh_truth(stop)


def run_demo(base: LabConfig, paths: DemoPaths, size: DemoSize, console: Console) -> tuple[DemoOutcome, Path, int]:
    """Run the demo's lab and drive it; returns the outcome, the session folder and the launcher's exit code."""
    from services.launcher.lab_run import run_lab_driven
    from services.tools.demo.demo_lab import write_demo_lab

    lab = write_demo_lab(base, paths, size)
    driver = DemoDriver(lab, base, paths, size, console)
    session, code = run_lab_driven(lab, driver.run)
    return driver.outcome, session.directory, code
