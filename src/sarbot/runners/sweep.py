"""``sarbot sweep``: many missions from one spec, on a local process pool or a Ray cluster, resumable.

A spec (:class:`SweepSpec`, YAML, read strictly: unknown keys are errors) crosses ``scenarios`` (built-in names,
files relative to the spec, ``random:A-B`` or ``<layout>:A-B`` for generated buildings) x ``strategies`` x
``configs`` (named override trees of the mission config) x ``seeds`` (a list, or ``"1-20"``). Each mission writes
its full run folder to ``OUT/<scenario>/<strategy>/<config>/<seed>/``. A mission whose ``report.json`` says it
finished is skipped when the sweep runs again (resume); one that fails is recorded there as ``error.json`` and
the sweep goes on. Everything a spec names is checked before the first mission starts. The tables and figures
are :mod:`sarbot.runners.sweep_summary`'s.

Backends: a local process pool (``jobs`` processes; each mission in its own worker, as ``sarbot run`` would run
it) or Ray (:func:`run_ray`: one task per mission with one CPU; the worker returns the run folder's files, which the
head writes, so the layout is the same on any cluster). A mission's report does not depend on the backend.
"""

from __future__ import annotations

import io
import json
import os
import re
import socket
import tarfile
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from sarbot.core.atomic import atomic_write_json, atomic_write_text
from sarbot.core.documents import DocumentError, format_errors, read_yaml, validate_strict

if TYPE_CHECKING:
    from sarbot.world.scenario import Scenario

FINISHED = ("no_frontiers", "all_blacklisted", "time_limit")  # terminations of a mission that ran to its end


class SweepError(ValueError):
    """A spec that cannot be run: the message names the file and field."""


def parse_ints(text: str | int | Sequence[int]) -> list[int]:
    """Seeds as a list: ``[1, 2]``, ``5``, ``"1-20"``, ``"1-5,8,10-12"`` (ranges inclusive, order kept)."""
    if isinstance(text, int):
        return [text]
    if not isinstance(text, str):
        return [int(v) for v in text]
    out: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        m = re.fullmatch(r"(\d+)(?:\s*-\s*(\d+))?", part)
        if m is None:
            raise ValueError(f"{part!r} is not N or A-B")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a or b - a > 100_000:
            raise ValueError(f"{part!r}: a range runs from low to high (at most 100,000 values)")
        out += range(a, b + 1)
    return out


class SweepSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    scenarios: Annotated[list[str], Field(min_length=1)]
    strategies: Annotated[list[str], Field(min_length=1)] = ["gain"]
    seeds: Annotated[list[int], Field(min_length=1)] = [1]
    configs: Annotated[dict[str, dict[str, Any]], Field(min_length=1)] = {"default": {}}
    camera: bool = False
    max_time_s: Annotated[float, Field(gt=0, le=86_400)] = 900.0
    # true: the generated building N (``random:A-B``) runs with mission seed N only, not with every seed (the
    # acceptance runs' pairing); other scenarios still cross every seed
    seed_per_building: bool = False

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_ranges(cls, v: Any) -> Any:
        if isinstance(v, str | int):
            return parse_ints(v)
        return v

    @field_validator("seeds")
    @classmethod
    def _seed_values(cls, v: list[int]) -> list[int]:
        if any(s < 0 for s in v) or len(set(v)) != len(v):
            raise ValueError("seeds must be distinct and >= 0")
        return v

    @field_validator("configs")
    @classmethod
    def _config_names(cls, v: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        for name in v:
            if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
                raise ValueError(f"config name {name!r}: letters, digits, '_', '-', '.' only (it names a folder)")
        return v


@dataclass(frozen=True, slots=True)
class Job:
    """One mission of a sweep."""

    scenario: str  # label: the folder name
    scenario_source: str  # a built-in name, or the scenario file's YAML text (so that any node can run it)
    strategy: str
    config: str
    overrides: dict[str, Any]
    seed: int
    camera: bool
    max_time_s: float
    out_dir: Path

    @property
    def key(self) -> tuple[str, str, str, int]:
        return (self.scenario, self.strategy, self.config, self.seed)


@dataclass(frozen=True, slots=True)
class Outcome:
    job: Job
    status: str  # "done", "skipped" (finished before), "failed"
    report: dict[str, Any] | None
    error: str | None = None


def load_spec(path: Path) -> SweepSpec:
    try:
        data = read_yaml(path)
        if not isinstance(data, dict):
            raise SweepError(f"{path}: a sweep spec must be a YAML mapping")
        return validate_strict(SweepSpec, data)
    except DocumentError as exc:
        raise SweepError(str(exc)) from None
    except ValidationError as exc:
        raise SweepError("; ".join(format_errors(str(path), exc))) from None


def _scenario_sources(spec: SweepSpec, spec_dir: Path, out: Path) -> list[tuple[str, str, int | None]]:
    """(label, source, building seed or None) per scenario entry; ``random:A-B`` (or ``offices:``, ``hall:``,
    ``rubble:`` for one layout) writes buildings A..B into ``out/_scenarios``."""
    import numpy as np

    from sarbot.world.generate import LAYOUTS, random_building
    from sarbot.world.scenario import builtin_names, scenario_yaml

    out_list: list[tuple[str, str, int | None]] = []
    for k, entry in enumerate(spec.scenarios):
        kind = entry.split(":", 1)[0]
        if ":" in entry and kind in ("random", *LAYOUTS):
            try:
                seeds = parse_ints(entry.split(":", 1)[1])
            except ValueError as exc:
                raise SweepError(f"scenarios.{k}: {exc}") from None
            layout = None if kind == "random" else kind
            stem = "building" if layout is None else layout
            for s in seeds:
                f = out / "_scenarios" / f"{stem}{s}.yaml"
                if not f.is_file():
                    building = random_building(np.random.default_rng(s), f"{stem}{s}", layout)
                    how = f"sarbot make-scenario --seed {s}" + (f" --layout {layout}" if layout else "")
                    atomic_write_text(f, scenario_yaml(building, how))
                out_list.append((f"{stem}{s}", str(f), s))
        elif entry in builtin_names():
            out_list.append((entry, entry, None))
        else:
            p = Path(entry).expanduser()
            p = p if p.is_absolute() else spec_dir / p
            out_list.append((p.stem, str(p.resolve()), None))
    labels = [lab for lab, _, _ in out_list]
    if len(set(labels)) != len(labels):
        raise SweepError(f"scenarios: two entries share a name ({', '.join(sorted(labels))}); rename a file")
    return out_list


def plan(spec: SweepSpec, spec_path: Path, out: Path) -> list[Job]:
    """Every mission of the spec, each input checked now (scenarios load, strategies exist, configs validate
    and suit each strategy): a SweepError names the first problem before anything runs."""
    from sarbot.explore.strategies import strategy_names
    from sarbot.mission.config import ConfigError, MissionConfig, check_strategy_options
    from sarbot.world.scenario import ScenarioError, builtin_names, load_scenario

    sources = _scenario_sources(spec, spec_path.parent, out)
    texts = []
    for label, src, building in sources:
        try:
            load_scenario(src)
            texts.append((label, src if src in builtin_names() else Path(src).read_text(), building))
        except (ScenarioError, OSError) as exc:
            raise SweepError(f"{spec_path}: scenarios: {label}: {exc}") from None
    known = [*strategy_names(), "scripted"]
    for k, s in enumerate(spec.strategies):
        if s not in known:
            raise SweepError(f"{spec_path}: strategies.{k}: {s!r} is not one of {', '.join(known)}")
    for name, tree in spec.configs.items():
        try:
            cfg = validate_strict(MissionConfig, tree)
        except ValidationError as exc:
            raise SweepError("; ".join(format_errors(f"{spec_path}: configs.{name}", exc))) from None
        for s in spec.strategies:
            if s == "scripted":
                continue
            try:
                check_strategy_options(cfg, s)
            except ConfigError as exc:
                raise SweepError(f"{spec_path}: configs.{name}: {exc}") from None
    return [
        Job(
            label,
            src,
            strategy,
            name,
            tree,
            seed,
            spec.camera,
            spec.max_time_s,
            out / label / strategy / name / str(seed),
        )
        for label, src, building in texts
        for strategy in spec.strategies
        for name, tree in spec.configs.items()
        for seed in spec.seeds
        if not (spec.seed_per_building and building is not None and seed != building)
    ]


def finished_report(out_dir: Path) -> dict[str, Any] | None:
    """The run folder's report if the mission ran to its end (not interrupted, not failed), else None."""
    f = out_dir / "report.json"
    if not f.is_file():
        return None
    try:
        report = json.loads(f.read_text())
    except (OSError, ValueError):
        return None
    return report if isinstance(report, dict) and report.get("termination") in FINISHED else None


def scenario_of(source: str, label: str) -> Scenario:
    """A job's scenario: a built-in one by name, else parsed from the YAML text the job carries."""
    from sarbot.core.documents import parse_yaml
    from sarbot.world.scenario import builtin_names, load_scenario, parse_scenario

    if source in builtin_names():
        return load_scenario(source)
    return parse_scenario(parse_yaml(source, f"{label}.yaml"), f"{label}.yaml")


def run_job(job: Job, out_dir: Path | None = None) -> Outcome:
    """One mission (in a worker process or task): its report, or the error that stopped it, recorded."""
    from sarbot.mission.config import MissionConfig
    from sarbot.mission.run import run_mission
    from sarbot.mission.team_run import run_team_mission, team_size

    where = out_dir or job.out_dir
    try:
        cfg = MissionConfig.model_validate(job.overrides)
        scenario = scenario_of(job.scenario_source, job.scenario)
        robots = team_size(cfg, scenario)
        if robots > 1:  # a config's team.robots (or the scenario's robots list): a team's mission
            report = run_team_mission(scenario, job.strategy, job.seed, robots, job.max_time_s, where, cfg, job.camera)
        else:
            report = run_mission(scenario, job.strategy, job.seed, job.max_time_s, where, cfg, job.camera)
    except Exception as exc:  # a failed mission is recorded and the sweep goes on
        message = f"{type(exc).__name__}: {exc}"
        atomic_write_json(where / "error.json", {"error": message})
        return Outcome(job, "failed", None, message)
    if report.get("termination") not in FINISHED:
        message = f"the mission ended {report.get('termination')}: {(report.get('error') or {}).get('message', '')}"
        atomic_write_json(where / "error.json", {"error": message})
        return Outcome(job, "failed", report, message)
    (where / "error.json").unlink(missing_ok=True)
    return Outcome(job, "done", report)


def run_local(jobs: Sequence[Job], workers: int) -> Iterator[Outcome]:
    """The missions on a local process pool, outcomes as they finish."""
    if workers <= 1:
        for j in jobs:
            yield run_job(j)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(workers) as pool:
        futures = [pool.submit(run_job, j) for j in jobs]
        for f in as_completed(futures):
            yield f.result()


def _pack(folder: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(folder, arcname=".")
    return buf.getvalue()


def _unpack(data: bytes, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(folder, filter="data")


def _ray_task(job: Job) -> tuple[Outcome, bytes]:
    """A Ray task: the mission in the worker's temporary folder; its files go back to the head as bytes."""
    with tempfile.TemporaryDirectory() as tmp:
        outcome = run_job(job, Path(tmp) / "run")
        return outcome, _pack(Path(tmp) / "run")


def check_ray_address(address: str) -> None:
    """``auto`` (start a local instance) or ``HOST:PORT`` that answers on TCP within 3 s; else SweepError."""
    if address == "auto":
        return
    m = re.fullmatch(r"(?:ray://)?([A-Za-z0-9.\-]+):(\d{1,5})", address)
    if m is None:
        raise SweepError(f"--ray {address!r}: expected auto or HOST:PORT")
    try:
        with socket.create_connection((m.group(1), int(m.group(2))), timeout=3.0):
            pass
    except OSError as exc:
        raise SweepError(f"--ray {address}: cannot reach a Ray head there ({exc.strerror or exc})") from None


def run_ray(jobs: Sequence[Job], address: str, num_cpus: int | None = None) -> Iterator[Outcome]:
    """The missions as Ray tasks (one CPU each), outcomes streamed back as they finish, files written here."""
    try:
        import ray
    except ImportError:
        raise SweepError("--ray needs the optional 'cluster' extra: pip install 'sarbot[cluster]'") from None
    own = not ray.is_initialized()
    if own:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no report home: the tests' network is loopback only
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address == "auto":
            kwargs |= {"num_cpus": num_cpus, "_node_ip_address": "127.0.0.1"}
        else:
            kwargs["address"] = address
        ray.init(**kwargs)
    try:
        task = ray.remote(num_cpus=1)(_ray_task)
        pending = {task.remote(j): j for j in jobs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                job = pending.pop(ref)
                outcome, files = ray.get(ref)
                _unpack(files, job.out_dir)
                yield Outcome(job, outcome.status, outcome.report, outcome.error)
    finally:
        if own:
            ray.shutdown()


def run_sweep(
    spec: SweepSpec,
    spec_path: Path,
    out: Path,
    workers: int = 1,
    ray_address: str | None = None,
    progress: Callable[[int, int, Outcome], None] | None = None,
) -> list[Outcome]:
    """Plan, skip what finished before, run the rest, write the summary; the outcomes in plan order."""
    from sarbot.runners.sweep_summary import write_summary

    if ray_address is not None:
        check_ray_address(ray_address)
    ordered = run_jobs(plan(spec, spec_path, out), workers, ray_address, progress)
    write_summary(out, ordered)
    return ordered


def run_jobs(
    jobs: Sequence[Job],
    workers: int = 1,
    ray_address: str | None = None,
    progress: Callable[[int, int, Outcome], None] | None = None,
) -> list[Outcome]:
    """Skip the jobs that finished before, run the rest on the chosen backend; the outcomes in ``jobs``' order."""
    outcomes: dict[tuple[str, str, str, int], Outcome] = {}
    todo = []
    for j in jobs:
        report = finished_report(j.out_dir)
        if report is not None:
            outcomes[j.key] = Outcome(j, "skipped", report)
        else:
            todo.append(j)
    done = len(outcomes)
    if progress is not None:
        for o in list(outcomes.values()):
            progress(done, len(jobs), o)
    stream = run_ray(todo, ray_address, workers) if ray_address is not None else run_local(todo, workers)
    for o in stream:
        outcomes[o.job.key] = o
        done += 1
        if progress is not None:
            progress(done, len(jobs), o)
    return [outcomes[j.key] for j in jobs]


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
