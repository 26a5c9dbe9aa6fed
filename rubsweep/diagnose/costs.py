"""What a diagnosis spent, by stage and by fit: wall seconds, model evaluations (simulations
through the compared record) and kernel steps. The report carries it (``cost_by_stage``,
``cost_by_fit``) so that a slow diagnosis says where its time went."""

from __future__ import annotations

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

    @property
    def seconds_by_fit(self) -> dict:
        """Seconds of each fit (the report's ``seconds_by_fit``)."""
        return {k: v["seconds"] for k, v in self.by_fit.items()}


class Meter:
    """Counts a simulator's evaluations and kernel steps between two readings."""

    def __init__(self, sim):
        self.sim = sim
        self.e0, self.s0 = sim.evaluations, sim.kernel_steps

    def read(self) -> tuple[int, int]:
        return self.sim.evaluations - self.e0, self.sim.kernel_steps - self.s0
