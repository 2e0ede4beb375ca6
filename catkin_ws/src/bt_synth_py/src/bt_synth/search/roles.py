"""One tree per role: coordinate-wise design of a team whose mission declares roles.

A mission with `roles` (`bt_synth.scenario`, e.g. hunting_roles: patrol
red_0 and red_1, trap red_2) needs one tree per role, and a role's tree is
only as good as what the other roles do beside it: the fitness is the
team's, from rollouts in which every role's tree ticks its own vehicles
(`FitnessEvaluator`, role).

The scheme chosen is coordinate-wise, one pass: the roles are designed one
after the other, in the order the scenario lists them; while role R is
designed, every other role runs a fixed tree: its starting tree (its
hand-designed `manual_tree`, or the tree the caller gives, e.g. the one a
vehicle runs now) until that role has been designed, its designed tree
after. The search of R sees an ordinary single-tree problem
(`ScenarioObjective` over the role evaluator), so every algorithm works
unchanged. A joint search over the product of the roles' trees would need
every algorithm to know about tuples of trees; coordinate-wise design is
the simple sound scheme: each stage's best is scored with the other roles'
current trees, and the last stage's f is the f of the final set of trees.

Budget. The whole evaluation budget is split between the roles designed,
as evenly as whole numbers allow (the first roles get the remainder), and
every stage is charged its share honestly (cache hits free, as always);
a budget smaller than the number of roles is refused. The yardstick of the
normalised income is the whole team on its hand-designed role trees.

The search's best tree of a stage becomes the role's tree even when it
scores below the starting tree (the report shows both incomes against the
same yardstick); the stages share the seed and the rollout seed, so the
same command writes the same trees.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from bt_synth.errors import InputError
from bt_synth.search.budget import RecordPoint

if TYPE_CHECKING:
    from bt_synth.library import Library
    from bt_synth.scenario import Scenario
    from bt_synth.search.session import SearchResult
    from bt_synth.tree import BehaviorTree


class StageReport(Protocol):
    """What a stage's report (synth's SynthReport) offers the role design: this module does not import synth."""

    role: str
    output: str
    result: SearchResult

    def to_dict(self) -> dict[str, Any]: ...

    def format_text(self) -> str: ...


# run_stage(role, the other roles' trees, budget share, on_record) -> the stage's report
StageRunner = Callable[[str, "dict[str, BehaviorTree]", int, Callable[[RecordPoint], None]], StageReport]

SUMMARY_FILE = "roles.json"


class StageInterrupted(Exception):
    """A stage's search was interrupted; `report` is that stage's report, then the whole design's so far."""

    def __init__(self, report: StageReport | RolesReport) -> None:
        super().__init__("role design interrupted")
        self.report = report


@dataclass
class RolesReport:
    """The stages of a role design, in order: `stages[i]` is the SynthReport of role `roles[i]`."""

    scenario: str
    roles: list[str]
    stages: list[StageReport] = field(default_factory=list)
    outputs: dict[str, str] = field(default_factory=dict)      # role -> tree file written
    vehicles: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def result(self) -> SearchResult:
        """The last stage's search result: its f is the final set of trees' f."""
        return self.stages[-1].result

    @property
    def output(self) -> str:
        return ", ".join(f"{role}: {path}" for role, path in self.outputs.items())

    def to_dict(self) -> dict:
        last = self.stages[-1]
        return {"scenario": self.scenario, "roles": {r: {"vehicles": list(self.vehicles[r]), "tree": self.outputs[r]}
                                                     for r in self.outputs},
                "scheme": "coordinate-wise, one pass, budget split between the roles",
                "f": last.to_dict()["f"], "income": last.to_dict().get("income"),
                "stages": [stage.to_dict() for stage in self.stages]}

    def format_text(self) -> str:
        lines = [f"roles of {self.scenario}: " + "; ".join(f"{r} ({', '.join(self.vehicles[r])}) -> "
                                                           f"{self.outputs[r]}" for r in self.outputs)]
        for stage in self.stages:
            lines.append(f"role {stage.role} (the other roles on their current trees):")
            lines.extend("  " + line for line in stage.format_text().splitlines())
        return "\n".join(lines)


def role_outputs(role: str, output: Path | str | None, out_dir: Path | str | None) -> tuple[Path | None, Path | None]:
    """Where a role's tree goes: `-o out.xml` -> `out.<role>.xml`; `--out DIR` -> `DIR/<role>/` (and roles.json)."""
    file = None
    if output is not None:
        path = Path(output)
        file = path.with_name(f"{path.stem}.{role}{path.suffix or '.xml'}")
    return file, (None if out_dir is None else Path(out_dir) / role)


def split_budget(budget: int, roles: list[str]) -> list[int]:
    """The budget shared between the roles, as evenly as whole numbers allow (the first get the rest)."""
    if budget < len(roles):
        raise InputError(f"the evaluation budget {budget} cannot be split between {len(roles)} roles "
                         f"({', '.join(roles)}): give at least {len(roles)}")
    share, rest = divmod(budget, len(roles))
    return [share + (1 if i < rest else 0) for i in range(len(roles))]


def design_roles(loaded: Scenario, lib: Library, *, design: list[str], start_trees: dict[str, BehaviorTree],
                 budget: int, run_stage: StageRunner,
                 on_record: Callable[[RecordPoint], None] | None) -> RolesReport:
    """Design the roles `design` one after the other (module docstring).

    `start_trees` holds every role's starting tree; `run_stage(role,
    role_trees, budget, on_record)` runs one stage's search and writes its
    files (a SynthReport with `.role`); an interrupted stage raises
    `StageInterrupted` with its report, which leaves here carrying the
    RolesReport of the stages so far.
    """
    mission = loaded.require_mission()
    report = RolesReport(scenario=loaded.name, roles=list(design),
                         vehicles={r: mission.roles[r].vehicles for r in mission.roles})
    current = dict(start_trees)
    done = 0
    elapsed = 0.0
    for role, share in zip(design, split_budget(budget, design)):
        def shifted(point: RecordPoint, offset: int = done, before: float = elapsed) -> None:
            if on_record is not None:
                on_record(dataclasses.replace(point, evaluations=point.evaluations + offset,
                                              elapsed=point.elapsed + before))
        others = {r: t for r, t in current.items() if r != role}
        try:
            stage = run_stage(role, others, share, shifted)
        except StageInterrupted as stop:
            stage_report = stop.report
            assert not isinstance(stage_report, RolesReport), "a stage raises with its own report"
            report.stages.append(stage_report)
            report.outputs[role] = stage_report.output
            stop.report = report
            raise
        report.stages.append(stage)
        report.outputs[role] = stage.output
        current[role] = stage.result.tree
        done += stage.result.evaluations
        elapsed += stage.result.elapsed
    return report
