"""Whether the parts of a fleet agree: same joint-plan digest, the fleet's vehicles covered exactly once,
every other part agreed too. Pure: the part's session (gcs/coordination/part.py) feeds it the hellos seen.

Two phases, so no part starts while another is about to refuse: a part says ``agreed`` once it sees the
whole fleet covered with its own digest and no conflict; it goes once every other part says ``agreed``
(or already ``flying``) as well.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from gcs.coordination.wire import Hello


@dataclass(frozen=True)
class Verdict:
    status: str  # refused | waiting | covered | go
    why: str  # refused: the one-line reason with its fix; waiting: what is missing; else ""


def _ids(vs: Sequence[str]) -> str:
    return ",".join(vs)


def judge(own: Hello, others: Mapping[str, Hello], fleet_ids: Sequence[str]) -> Verdict:
    """The verdict of ``own`` given the latest hello of every other part still alive."""
    for h in sorted(others.values(), key=lambda h: h.vehicles):
        if h.digest != own.digest:
            ver = (f"gcs {h.gcs_version} there, {own.gcs_version} here" if h.gcs_version != own.gcs_version
                   else f"same gcs {own.gcs_version}")
            return Verdict("refused", f"part {h.part} (vehicles {_ids(h.vehicles)}) has joint-plan digest "
                                      f"{h.digest[:12]}, this part {own.digest[:12]} ({ver}): the fleet files or "
                                      "the software differ; fly every part from the same fleet file and gcs version")
    for h in sorted(others.values(), key=lambda h: h.vehicles):
        if h.mode != own.mode:
            return Verdict("refused", f"part {h.part} (vehicles {_ids(h.vehicles)}) flies in {h.mode}, this part in "
                                      f"{own.mode}: start every part with --realtime, or every part without it")
    if own.state == "agreeing":
        flying = sorted(h.part for h in others.values() if h.state in ("flying", "done"))
        if flying:
            return Verdict("refused", f"parts {', '.join(flying)} of this fleet already fly; a part cannot join a "
                                      "fleet in flight: start every part again, together")
    for h in sorted(others.values(), key=lambda h: h.vehicles):
        if h.state == "refused":
            return Verdict("refused", f"part {h.part} (vehicles {_ids(h.vehicles)}) refused the agreement; "
                                      "see its own error, fix it and start every part again")
    owner: dict[str, str] = {}
    for h in (own, *sorted(others.values(), key=lambda h: h.vehicles)):
        for v in h.vehicles:
            if v in owner:
                return Verdict("refused", f"vehicle {v} is in two parts ({owner[v]} and {h.part}); give each "
                                          "part its own --vehicles, every vehicle in exactly one")
            if v not in fleet_ids:
                return Verdict("refused", f"part {h.part} flies vehicle {v}, which is not in this fleet "
                                          f"({_ids(fleet_ids)})")
            owner[v] = h.part
    missing = [v for v in fleet_ids if v not in owner]
    if missing:
        return Verdict("waiting", f"no part flies vehicles {_ids(missing)}")
    late = [h for h in others.values() if h.state not in ("agreed", "flying")]
    if late:
        return Verdict("covered", f"parts {', '.join(sorted(h.part for h in late))} have not agreed yet")
    return Verdict("go", "")
