"""What a diagnosis spent, by stage and by fit: wall seconds, model evaluations (simulations
through the compared record) and kernel steps. The report carries it (``cost_by_stage``,
``cost_by_fit``) so that a slow diagnosis says where its time went."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field


@dataclass
class Costs:
    """Seconds, evaluations and kernel steps of each fit, summed by stage. ``stage`` is the stage
    the fits added next belong to (the diagnosis sets it: nominal, singles, refits, pairs,
    discovery). Evaluations and steps of fits run side by side add up (CPU work, not wall time)."""

    stage: str = "nominal"
    by_fit: dict = field(default_factory=dict)  # fit name -> {"seconds", "evaluations", "kernel_steps"}
    by_stage: dict = field(default_factory=dict)  # stage -> the same, summed; and its wall seconds

    def add(self, name: str, seconds: float, evaluations: int, steps: int, stage: str | None = None) -> None:
        """One fit's cost (a fit refitted later adds to its own entry)."""
        for table, key in ((self.by_fit, name), (self.by_stage, stage or self.stage)):
            row = table.setdefault(key, {"seconds": 0.0, "evaluations": 0, "kernel_steps": 0})
            row["seconds"] += seconds
            row["evaluations"] += int(evaluations)
            row["kernel_steps"] += int(steps)

    def wall(self, stage: str, seconds: float) -> None:
        """The wall time of a stage (its fits' seconds add up CPU time where they ran side by side)."""
        row = self.by_stage.setdefault(stage, {"seconds": 0.0, "evaluations": 0, "kernel_steps": 0})
        row["wall_seconds"] = row.get("wall_seconds", 0.0) + seconds

    @contextmanager
    def measure(self, name: str, stage: str, sim):
        """Time the block as ``name`` of ``stage``: its wall seconds, and the evaluations and kernel
        steps on the simulator ``sim``, less what fits of that stage added during the block (a
        search that runs fits of its own, discovery's, is not counted twice)."""
        before = dict(self.by_stage.get(stage, {}))
        t0, e0, s0 = time.perf_counter(), sim.evaluations, sim.kernel_steps
        yield
        after = self.by_stage.get(stage, {})
        inner = {k: after.get(k, 0) - before.get(k, 0) for k in ("evaluations", "kernel_steps", "wall_seconds")}
        sec = time.perf_counter() - t0 - inner["wall_seconds"]
        self.add(name, sec, sim.evaluations - e0 - inner["evaluations"], sim.kernel_steps - s0 - inner["kernel_steps"], stage)
        self.wall(stage, sec)

    @property
    def seconds_by_fit(self) -> dict:
        """Seconds of each fit (the report's ``seconds_by_fit``)."""
        return {k: v["seconds"] for k, v in self.by_fit.items()}


def counted(sim, fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, and the evaluations and kernel steps it made on the simulator
    ``sim``, which is left as it was: the caller adds them to its own simulator, the same whether
    ``fn`` ran in this process or on a worker's copy."""
    e0, s0 = sim.evaluations, sim.kernel_steps
    out = fn(*args, **kwargs)
    spent = sim.evaluations - e0, sim.kernel_steps - s0
    sim.evaluations, sim.kernel_steps = e0, s0
    return out, *spent


def charge(sim, evaluations: int, steps: int) -> None:
    """Add work done on a copy of ``sim`` (see :func:`counted`) to ``sim``."""
    sim.evaluations += int(evaluations)
    sim.kernel_steps += int(steps)
