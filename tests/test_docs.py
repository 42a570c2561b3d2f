"""Every shell command that README.md and docs/*.md document is run, composed or checked against CI here.

Why: a documented command that silently stops working is worse than none. Each command is matched by one
explicit rule in ``RULES``; a command no rule knows fails ``test_every_documented_command_has_a_rule``, so a
new command in the docs needs a rule here (and the docs and this file stay in sync).

- set-up and test commands (venv, ``pip install``, ``pytest``): CI (``.ci/run``) runs them; checked there;
- ``python train.py -m ...``: one small sweep runs for real (and the report is built from it), every job of
  every other sweep is composed in-process and its plugins are built;
- ``preset=paper`` / a hub dataset that does not exist offline: ``--cfg job`` (every override parses and
  composes);
- everything else runs for real with tiny settings appended, in a shared workspace, two processes at a time
  in the background while the in-process checks run.
"""

from __future__ import annotations

import heapq
import itertools
import json
import os
import re
import shlex
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from tests.conftest import ROOT, compose_config
from tests.helpers import warm

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL_FENCES = {"bash", "sh", "shell"}
# a fence may be indented (inside a list item): its lines are read stripped
FENCE = re.compile(r"^[ \t]*```(\w*)[^\n]*\n(.*?)^[ \t]*```", re.M | re.S)
INLINE = re.compile(r"`([^`]+)`")

# The documented placeholders, made concrete: the one real sweep and the main run write exactly here, so
# `multirun/<date>/<time>`, `multirun/` and `outputs/<date>/<time>_smolvla-thermal-masked/policy` are literal.
DATE, TIME = "2026-01-01", "10-00-00"
SWEEP_DIR = f"multirun/{DATE}/{TIME}"
PRETRAIN = f"{DATE}/09-00-00"  # `multirun/<pretrain>/...`: composed only, never read
PLAIN = "python train.py"  # the main job: its run feeds evaluate, resume, preview and precompute
PLAIN_RUN = f"outputs/{DATE}/{TIME}_smolvla-thermal-masked"  # README: <time>_<backbone>-<sensor>-<repr.>
PARALLEL = 2  # background processes at a time (2 CPU cores)
TIMEOUT_S = 600
ENV = {
    **os.environ,
    "HF_HUB_OFFLINE": "1",
    "WANDB_MODE": "offline",
    "WANDB_SILENT": "true",
    "TOKENIZERS_PARALLELISM": "false",
    "OMP_NUM_THREADS": "1",  # two runs share two cores
    "PYTHONPATH": str(ROOT),
}


@dataclass(frozen=True)
class DocCommand:
    """One documented command and where it is written."""

    where: str  # "README.md:31"
    text: str

    def __str__(self) -> str:
        return f"{self.where}: {self.text}"


def strip_comment(line: str) -> str:
    """``line`` without a trailing ``# comment`` (a ``#`` after whitespace, outside quotes)."""
    quote = None
    for i, char in enumerate(line):
        if quote:
            quote = None if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def extract(name: str, markdown: str) -> list[DocCommand]:
    """Shell-fence lines (continuations joined, comments dropped) and inline `python ...` spans of prose."""
    found: list[tuple[int, str]] = []
    prose = markdown
    for block in FENCE.finditer(markdown):
        # blank the block out of the prose (same length, so line numbers stay right)
        prose = prose[: block.start()] + re.sub(r"[^\n]", " ", block.group(0)) + prose[block.end() :]
        if block.group(1) not in SHELL_FENCES:
            continue
        first = markdown.count("\n", 0, block.start(2)) + 1
        pending, start = "", 0
        for i, line in enumerate(block.group(2).splitlines()):
            stripped = line.strip()
            if not pending and (not stripped or stripped.startswith("#")):
                continue
            start = start if pending else first + i
            if stripped.endswith("\\"):
                pending += stripped[:-1] + " "
                continue
            text = " ".join(strip_comment(pending + stripped).split())
            pending = ""
            if text:
                found.append((start, text))
    for span in INLINE.finditer(prose):
        text = " ".join(span.group(1).split())
        if text.startswith("python "):
            found.append((prose.count("\n", 0, span.start()) + 1, text))
    return [DocCommand(f"{name}:{line}", text) for line, text in sorted(found)]


def documented() -> list[DocCommand]:
    return [c for doc in DOCS for c in extract(doc.relative_to(ROOT).as_posix(), doc.read_text())]


@dataclass(frozen=True)
class Rule:
    """Commands that fully match ``pattern`` are handled as ``kind``."""

    kind: str
    pattern: str

    def matches(self, text: str) -> bool:
        return re.fullmatch(self.pattern, text) is not None


# First match wins. Every documented command must match one (test_every_documented_command_has_a_rule).
RULES = [
    Rule("ci", r"python3\.12 -m venv \.venv && source \.venv/bin/activate"),
    Rule("ci", r'pip install uv && uv pip install -e "\.\[dev\]"'),
    Rule("ci", r"pytest"),
    Rule("sweep", r"python train\.py -m representation=rgb,raw,masked"),  # the one sweep run for real
    Rule("experiments", r"python train\.py -m experiment=<name>"),  # every conf/experiment/*.yaml
    Rule("search", r"python train\.py -m hparams_search=\S+"),  # Optuna's params are not a grid
    Rule("compose", r"python train\.py -m( \S+)+"),
    Rule("cfg_job", r"python train\.py( \S+)* (preset=paper|data\.repo_id=you/\S+)( \S+)*"),  # needs a hub
    Rule("cfg_job", r"python (record|deploy)\.py( \S+)* robot=so101( .+)*"),  # needs the arm
    Rule("train_recorded", r"python train\.py data=lerobot data\.repo_id=omnivla/recorded( \S+)*"),
    Rule("train", r"python train\.py( \S+)*"),
    Rule("train", r"python train\.py eval='\{[^']*\}'"),
    Rule("evaluate", r"python evaluate\.py checkpoint=outputs/(\.\.\.|<date>/<time>_[\w-]+)/policy( \S+)*"),
    Rule("record", r"python -m omnivla\.sim\.record( \S+=\S+)+"),
    Rule("record_arm", r"python record\.py( \S+)*"),
    Rule("deploy", r"python deploy\.py checkpoint=outputs/\.\.\./policy( \S+)*"),
    Rule("report", r"python -m omnivla\.eval\.report (multirun/\S*|outputs/|<sweep folder>)( -o \S+)?"),
    Rule("preview", r"python -m omnivla\.preview"),
    Rule("calibrate", r"python -m omnivla\.calibrate \S+\.yaml -o \S+\.yaml"),
    Rule("precompute", r"python -m omnivla\.data\.precompute <train overrides>"),
    Rule("lerobot_view", r"python -m omnivla\.data\.lerobot_view <train overrides> --out \S+"),
    Rule("view", r"python -m omnivla\.view <train overrides> --episode \d+ --save \S+\.rrd"),
    # a bare mention of a tool (a table cell): checked by the tool's first full documented command
    Rule("bare", r"python (evaluate\.py|-m omnivla\.eval\.report|-m omnivla\.sim\.record|-m omnivla\.view)"),
]


def rule_for(text: str) -> Rule | None:
    return next((r for r in RULES if r.matches(text)), None)


COMMANDS = documented()


def of_kind(*kinds: str) -> list[DocCommand]:
    return [c for c in COMMANDS if (r := rule_for(c.text)) is not None and r.kind in kinds]


def ids(commands: list[DocCommand]) -> list[str]:
    return [str(c) for c in commands]


def concrete(text: str) -> str:
    """The documented placeholders replaced by this test's folders.

    ``outputs/.../`` is the main run's folder (the MuJoCo policy of a ``sim=mujoco`` evaluation is
    substituted when its run has finished).
    """
    if "sim=mujoco" not in text.split():
        text = text.replace("outputs/.../", f"{PLAIN_RUN}/")
    return (
        text.replace("<pretrain>", PRETRAIN)
        .replace("<sweep folder>", SWEEP_DIR)
        .replace("multirun/<date>/<time>", SWEEP_DIR)
        .replace("<date>", DATE)
        .replace("<time>", TIME)
    )


def argv_of(text: str) -> list[str]:
    """The shell's words (quotes removed, $VARS expanded); ``python`` is this interpreter."""
    words = [os.path.expandvars(w) for w in shlex.split(text)]
    assert words[0] == "python", text
    if words[1].endswith(".py"):
        return [sys.executable, str(ROOT / words[1]), *words[2:]]
    return [sys.executable, *words[1:]]


def full_command(bare: str) -> str:
    """The first documented command that gives the barely mentioned tool (`python evaluate.py`) arguments."""
    full = next((c.text for c in COMMANDS if c.text.startswith(bare + " ") and rule_for(c.text)), None)
    assert full is not None, f"`{bare}` is mentioned, but no documented command runs it with arguments"
    return full


# ------------------------------------------------------------------ the rules


def test_every_documented_command_has_a_rule():
    assert len(COMMANDS) > 30, f"extraction found only {len(COMMANDS)} commands in {DOCS}"
    unknown = [str(c) for c in COMMANDS if rule_for(c.text) is None]
    assert not unknown, "documented commands this test does not know how to run (add a rule):\n" + "\n".join(
        unknown
    )


def test_an_unknown_or_broken_command_fails():
    """The checks can fail: a new kind of command has no rule, a wrong override does not compose."""
    markdown = (
        "Run `python -m omnivla.nowhere --fast` first.\n\n"
        "```bash\n# a comment\npython train.py -m sensor=thermal \\\n  representation=rgb,raw  # why\n"
        "hf download lerobot/smolvla_base\n```\n"
        "- a list item with its own block:\n\n  ```bash\n  python evaluate.py\n  ```\n\n"
        "  and `python -m omnivla.preview` after it\n"
    )
    found = extract("SCRATCH.md", markdown)
    assert [str(c) for c in found] == [
        "SCRATCH.md:1: python -m omnivla.nowhere --fast",
        "SCRATCH.md:5: python train.py -m sensor=thermal representation=rgb,raw",
        "SCRATCH.md:7: hf download lerobot/smolvla_base",
        "SCRATCH.md:12: python evaluate.py",
        "SCRATCH.md:15: python -m omnivla.preview",
    ]
    assert [rule_for(c.text) is None for c in found] == [True, False, True, False, False]
    # a scratch copy of README with a documented override broken (preset=papr): --cfg job fails on it
    scratch = extract("README.md (scratch)", (ROOT / "README.md").read_text().replace("=paper", "=papr"))
    broken = next(c for c in scratch if "preset=papr" in c.text and rule_for(c.text).kind == "cfg_job")
    result = run_now(broken)
    assert result.returncode != 0 and "preset/papr" in result.stderr, f"{broken}\n{result.report()}"
    with pytest.raises(Exception, match="pi00"):
        composed_jobs(DocCommand("scratch", "python train.py -m backbone=smolvla,pi00"))


# ------------------------------------------------------------------ set-up and tests: CI runs them


def ci_form(command: str) -> str:
    """A command as CI writes it: the interpreter (`python -m`, `"$PY" -m`) and `-q` dropped."""
    command = re.sub(r"^(python[\d.]*|\"\$PY\") -m ", "", command.strip())
    return " ".join(w for w in command.split() if w != "-q")


@pytest.mark.parametrize("cmd", of_kind("ci"), ids=ids(of_kind("ci")))
def test_setup_and_test_commands_are_what_ci_runs(cmd):
    """CI builds a fresh venv and runs the tests, so the documented set-up and test commands are CI's own."""
    ci = (ROOT / ".ci" / "run").read_text()
    lines = {ci_form(line) for line in ci.splitlines() if line.strip() and not line.lstrip().startswith("#")}
    for part in cmd.text.split("&&"):
        assert ci_form(part) in lines, f"{cmd}: `{part.strip()}` is not in .ci/run"
    if "python3.12" in cmd.text:  # CI's $PY: python3.12 first
        assert re.search(r"for candidate in python3\.12 ", ci), f"{cmd}: .ci/run does not prefer python3.12"


# ------------------------------------------------------------------ sweeps: every job composed


_composed: dict[str, object] = {}


def composed_jobs(cmd: DocCommand) -> list[list[str]]:
    """Every job of the sweep, as Hydra's basic sweeper forms it, composed and its plugins built.

    The experiment's ``hydra.sweeper.params`` and the command's overrides; a command-line value replaces the
    sweep's list for its key, as in Hydra.
    """
    # imported here, not at collection: lightning takes seconds, and the background runs start first
    from omnivla.perception.pipeline import SensorPipeline, build_plugin
    from omnivla.registry import BACKBONES
    from omnivla.training.entry import eval_config
    from tests.test_experiments import jobs

    overrides = argv_of(concrete(cmd.text))[3:]
    parsed = OverridesParser.create().parse_overrides(overrides)
    base = compose_config([o.input_line for o in parsed if not o.is_sweep_override()])
    params = {str(k): str(v) for k, v in (base.hydra.sweeper.params or {}).items()}
    fixed = []
    for o in parsed:
        key = o.get_key_element()
        if o.is_sweep_override():
            params[key] = ",".join(o.sweep_string_iterator())
        elif key in params:
            params[key] = o.get_value_element_as_str()
        else:
            fixed.append(o.input_line)
    assert params, f"{cmd}: a multirun that sweeps nothing"
    expanded = jobs(params)
    for job in expanded:
        cfg = compose_config([*fixed, *job])
        for key, value in (o.split("=", 1) for o in job):
            choices = cfg.hydra.runtime.choices
            got = choices[key] if key in choices else OmegaConf.select(cfg, key)
            assert str(got) == ("None" if value == "null" else value), f"{cmd}: job {job}: {key} is {got}"
        pipeline = SensorPipeline.from_config(
            cfg.sensor, cfg.representation, cfg.segmenter, cfg.prompter, rgb_key=cfg.data.rgb_key
        )
        assert set(pipeline.sensors) == set(cfg.sensor)
        assert build_plugin(BACKBONES, cfg.backbone, "backbone").registry_name == cfg.backbone.plugin
        assert cfg.run_name and list(cfg.data.tasks)  # interpolations resolve
        _ = cfg.init_from  # e.g. table3_adapt's adapt.pretrained.<representation>
        if cfg.eval is not None:
            eval_config(cfg, Path("job"))  # an unknown eval key fails here, as before training
    return expanded


def expanded(cmd: DocCommand) -> list[DocCommand]:
    """`experiment=<name>`: each experiment that no full documented command names, composed here."""
    if rule_for(cmd.text).kind != "experiments":
        return [cmd]
    named = {w for c in of_kind("compose") for w in c.text.split() if w.startswith("experiment=")}
    names = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml"))
    return [
        DocCommand(cmd.where, cmd.text.replace("<name>", n)) for n in names if f"experiment={n}" not in named
    ]


@pytest.mark.parametrize("cmd", of_kind("compose", "experiments"), ids=ids(of_kind("compose", "experiments")))
def test_documented_sweep_composes_every_job(cmd, runner):
    """Running every job is too slow; composing each one checks every override and swept value.

    ``runner``: the background runs start before these in-process checks, which then overlap them.
    """
    for each in expanded(cmd):
        check_composes(each)


def check_composes(cmd: DocCommand) -> None:
    if cmd.text not in _composed:  # the same command in several places is composed once
        try:
            _composed[cmd.text] = composed_jobs(cmd)
        except Exception as exc:  # reported for every place the command is written
            _composed[cmd.text] = exc
    outcome = _composed[cmd.text]
    if isinstance(outcome, Exception):
        pytest.fail(f"{cmd}: {type(outcome).__name__}: {outcome}")
    assert outcome, cmd


@dataclass
class Outcome:
    """A finished documented command."""

    cmd: str
    argv: list[str]
    returncode: int
    stdout: str
    stderr: str
    seconds: float = 0.0
    run_dir: Path | None = None  # where a train.py run wrote

    def report(self) -> str:
        return (
            f"`{self.cmd}` ran as: {shlex.join(self.argv)}\n"
            f"exit {self.returncode} after {self.seconds:.0f} s; stderr tail:\n{self.stderr[-4000:]}"
        )


# ------------------------------------------------------- --cfg job: needs weights or data offline lacks


def run_now(cmd: DocCommand) -> Outcome:
    argv = [*argv_of(concrete(cmd.text)), "--cfg", "job"]
    p = warm.run(argv, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=TIMEOUT_S)
    return Outcome(cmd.text, argv, p.returncode, p.stdout, p.stderr)


@pytest.mark.parametrize("cmd", of_kind("search"), ids=ids(of_kind("search")))
def test_documented_search_composes_with_its_sweeper(cmd):
    """A hyperparameter search (its trials run for real in tests/test_cluster.py): the search config, the
    sweeper it names and the metric it maximises compose."""
    from omnivla.training.entry import eval_config

    cfg = compose_config(argv_of(cmd.text)[3:])
    assert cfg.hydra.sweeper._target_.endswith("OptunaSweeper") and cfg.hydra.sweeper.params, cmd
    assert cfg.optimized_metric and cfg.eval is not None, cmd
    eval_config(cfg, Path("job"))


@pytest.mark.parametrize("cmd", of_kind("cfg_job"), ids=ids(of_kind("cfg_job")))
def test_documented_paper_command_composes(cmd):
    """Pretrained weights and hub datasets are out of reach offline: ``--cfg job`` composes and prints."""
    result = run_now(cmd)
    assert result.returncode == 0, f"{cmd}\n{result.report()}"
    printed = OmegaConf.create(yaml.safe_load(result.stdout))
    for word in result.argv[2:-2]:
        key, value = word.split("=", 1)
        if "." in key:  # a value override (not a group choice): printed as given (true as True)
            got = OmegaConf.select(printed, key.lstrip("+"))
            assert str(got) == value or got == yaml.safe_load(value), f"{cmd}: {key}"


# ------------------------------------------------------------------ run for real


@dataclass
class Job:
    """How one documented command runs: its argv (built once its dependencies finished) and its checks."""

    after: list[str] = field(default_factory=list)  # documented commands whose runs it reads
    argv: Callable[[list[Outcome]], list[str]] = lambda deps: []
    prepare: Callable[[], None] = lambda: None
    check: Callable[[Outcome], None] = lambda outcome: None


class Slots:
    """``n`` processes at a time, handed out in ticket order (submission order), so the long runs go first."""

    def __init__(self, n: int) -> None:
        self._cond = threading.Condition()
        self._free = n
        self._waiting: list[int] = []

    @contextmanager
    def hold(self, ticket: int) -> Iterator[None]:
        with self._cond:
            heapq.heappush(self._waiting, ticket)
            self._cond.wait_for(lambda: self._free > 0 and self._waiting[0] == ticket)
            heapq.heappop(self._waiting)
            self._free -= 1
            self._cond.notify_all()
        try:
            yield
        finally:
            with self._cond:
                self._free += 1
                self._cond.notify_all()


class Runner:
    """Runs the documented commands in one workspace (cwd), ``PARALLEL`` at a time, each once."""

    def __init__(self, workspace: Path, tiny: list[str]) -> None:
        self.ws = workspace
        self.tiny = [*tiny, "train.max_steps=2"]
        self._pool = ThreadPoolExecutor(max_workers=64)
        self._slots = Slots(PARALLEL)
        self._tickets = itertools.count()
        self._lock = threading.RLock()
        self._jobs: dict[str, tuple[Job, Future[Outcome]]] = {}
        self._procs: set[warm.Popen | subprocess.Popen] = set()
        self._train_slots: dict[str, str] = {}
        self._evals = itertools.count()
        self._closed = False

    def submit(self, text: str) -> tuple[Job, Future[Outcome]]:
        rule = rule_for(text)
        if rule is not None and rule.kind == "bare":  # the tool's first full documented command checks it
            return self.submit(full_command(text))
        key = concrete(text)  # `multirun/<date>/<time>` and `<sweep folder>` are one report
        with self._lock:
            if key not in self._jobs:
                job = self.job(text)
                after = [self.submit(t)[1] for t in job.after]
                ticket = next(self._tickets)
                self._jobs[key] = job, self._pool.submit(self._run, text, job, after, ticket)
            return self._jobs[key]

    def result(self, text: str) -> tuple[Job, Outcome]:
        job, future = self.submit(text)
        return job, future.result()

    def _run(self, text: str, job: Job, after: list[Future[Outcome]], ticket: int) -> Outcome:
        deps = [f.result() for f in after]
        failed = next((d for d in deps if d.returncode != 0), None)
        if failed is not None:
            return Outcome(text, [], -1, "", f"needs `{failed.cmd}`, which failed:\n{failed.report()}")
        argv = job.argv(deps)
        job.prepare()
        with self._slots.hold(ticket):
            if self._closed:
                return Outcome(text, argv, -1, "", "cancelled")
            start = time.monotonic()
            proc = warm.popen(argv, cwd=self.ws, env=ENV, stdout=-1, stderr=-1, text=True)
            self._procs.add(proc)
            try:
                out, err = proc.communicate(timeout=TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, err = proc.communicate()
            finally:
                self._procs.discard(proc)
        outcome = Outcome(text, argv, proc.returncode, out, err, time.monotonic() - start)
        slot = self._train_slots.get(text)
        if slot is not None:
            found = sorted((self.ws / "outputs" / DATE).glob(f"{slot}_*"))
            outcome.run_dir = found[0] if len(found) == 1 else None
        return outcome

    def close(self) -> None:
        self._closed = True
        for proc in list(self._procs):
            proc.kill()
        self._pool.shutdown(wait=True, cancel_futures=True)

    # -------------------------------------------------------------- one Job per kind of command

    def job(self, text: str) -> Job:
        rule = rule_for(text)
        assert rule is not None, text
        return getattr(self, f"_{rule.kind}")(text)

    def _train(self, text: str) -> Job:
        """A single run: tiny data, 2 steps, csv logging; the run folder under outputs/<date>/."""
        slot = TIME if text == PLAIN else f"10-01-{len(self._train_slots):02d}"
        self._train_slots[text] = slot
        words = argv_of(concrete(text))
        extra = list(self.tiny)
        resume = "ckpt_path=outputs/.../checkpoints/last.ckpt" in text
        if resume:
            extra.append("train.max_steps=3")  # the step count continues from the checkpoint's 2
        if "data=mujoco" in words:
            extra.append("data.episodes_per_task=1")  # MuJoCo expert episodes cost seconds each
        if any(w.startswith("eval=") for w in words):
            extra += ["eval.trials=1", "++eval.max_steps=2", "++eval.videos=0"]
        extra.append(f"hydra.run.dir=outputs/{DATE}/{slot}_${{run_name}}")

        def check(outcome: Outcome) -> None:
            assert outcome.run_dir is not None, f"no run folder outputs/{DATE}/{slot}_*"
            assert (outcome.run_dir / "policy" / "model.safetensors").is_file(), "no exported policy"
            metrics = json.loads((outcome.run_dir / "metrics.json").read_text())
            assert metrics["global_step"] == (3 if resume else 2), metrics
            if any(w.startswith("eval=") for w in words):
                assert json.loads((outcome.run_dir / "eval" / "summary.json").read_text())

        return Job(after=[PLAIN] if resume else [], argv=lambda deps: words + extra, check=check)

    def _sweep(self, text: str) -> Job:
        """The README's own sweep, end to end, into multirun/<date>/<time> (the report commands read it)."""
        words = [*argv_of(text), *self.tiny, f"hydra.sweep.dir={SWEEP_DIR}"]
        values = [w.split("=", 1)[1].split(",") for w in words[3:] if "," in w]
        n_jobs = len(list(itertools.product(*values)))

        def check(outcome: Outcome) -> None:
            # the jobs' folders (<num>_<run name>); the report commands, which read this sweep once it has
            # finished, may have added report/ by the time this check runs
            runs = sorted(p for p in (self.ws / SWEEP_DIR).iterdir() if p.is_dir() and p.name[0].isdigit())
            assert len(runs) == n_jobs, [p.name for p in runs]
            for run in runs:
                assert not (run / "FAILED.txt").exists(), (run / "FAILED.txt").read_text()[-3000:]
                assert (run / "policy" / "model.safetensors").is_file(), run

        return Job(argv=lambda deps: words, check=check)

    def _evaluate(self, text: str) -> Job:
        """Closed loop on a policy this test trained: the MuJoCo run's for sim=mujoco, else the main run's."""
        source = PLAIN
        if "sim=mujoco" in text.split():
            source = next((c.text for c in of_kind("train") if "data=mujoco" in c.text.split()), "")
            assert source, f"{text}: no documented `python train.py data=mujoco ...` trains its policy"
        out = f"outputs/eval/{DATE}/{next(self._evals):02d}"
        words = argv_of(concrete(text))

        def argv(deps: list[Outcome]) -> list[str]:
            policy = str(deps[0].run_dir.relative_to(self.ws) / "policy")  # the MuJoCo run's
            return [w.replace("outputs/.../policy", policy) for w in words] + [
                "trials=1",
                "videos=0",
                "max_steps=2",
                f"hydra.run.dir={out}",
            ]

        def check(outcome: Outcome) -> None:
            checkpoint = next(w for w in outcome.argv if w.startswith("checkpoint="))
            assert (self.ws / checkpoint.split("=", 1)[1] / "config.json").is_file(), checkpoint
            summary = json.loads((self.ws / out / "summary.json").read_text())
            per_task = {task: s for task, s in summary.items() if task != "all"}  # "all": their aggregate
            assert per_task and all(s["trials"] == 1 for s in per_task.values()), summary

        return Job(after=[source], argv=argv, check=check)

    def _record(self, text: str) -> Job:
        """MuJoCo expert demonstrations: one short episode per task, tasks/cameras/shift/out as documented."""
        words = [re.sub(r"^episodes=\d+$", "episodes=1", w) for w in argv_of(text)]
        if not any(w.startswith("episode_length=") for w in words):
            words.append("episode_length=12")

        def check(outcome: Outcome) -> None:
            printed = re.findall(r"^dataset: (.+)$", outcome.stdout, re.M)
            assert printed, outcome.stdout[-2000:]
            root = Path(printed[-1])
            assert (root / "meta" / "info.json").is_file(), root
            out = next((w.split("=", 1)[1] for w in words if w.startswith("out=")), None)
            expected = self.ws / out if out else self.ws / "data"
            assert (root if out else root.parent) == expected.resolve(), root

        return Job(argv=lambda deps: words, check=check)

    def _record_arm(self, text: str) -> Job:
        """The simulated arm with its scripted expert: 1 s episodes of 32 x 32 images, no keyboard."""
        words = [*argv_of(text), "dataset.episode_time_s=1", "robot.image_size=[32,32]", "keyboard=false"]
        words.append(f"hydra.run.dir=outputs/record/{DATE}/{TIME}")
        root = self.ws / next(w.split("=", 1)[1] for w in words if w.startswith("dataset.root="))

        def check(outcome: Outcome) -> None:
            info = json.loads((root / "meta" / "info.json").read_text())
            episodes = next((int(w.split("=")[1]) for w in words if w.startswith("dataset.num_episodes=")), 2)
            assert info["total_episodes"] == episodes and "streams.thermal" in info["features"], info
            assert not root.with_name(root.name + ".partial").exists()

        return Job(argv=lambda deps: words, check=check)

    def _train_recorded(self, text: str) -> Job:
        """Training on the dataset the documented `python record.py` wrote (2 steps)."""
        record = next((c.text for c in of_kind("record_arm")), "")
        assert record, f"{text}: no documented `python record.py ...` writes its dataset"
        slot = f"10-02-{len(self._train_slots):02d}"
        self._train_slots[text] = slot
        words = argv_of(text) + [
            "preset=smoke",
            "train.max_steps=2",
            "train.batch_size=2",
            "logger=csv",
            f"hydra.run.dir=outputs/{DATE}/{slot}_${{run_name}}",
        ]

        def check(outcome: Outcome) -> None:
            assert (
                outcome.run_dir is not None and (outcome.run_dir / "policy" / "model.safetensors").is_file()
            )

        return Job(after=[record], argv=lambda deps: words, check=check)

    def _deploy(self, text: str) -> Job:
        """The policy trained on the recorded dataset drives the simulated arm for 1 s."""
        source = next((c.text for c in of_kind("train_recorded")), "")
        assert source, f"{text}: no documented `python train.py data=lerobot ...` trains its policy"
        out = f"outputs/deploy/{DATE}/{TIME}"
        words = [*argv_of(text), "duration_s=1", f"hydra.run.dir={out}"]

        def argv(deps: list[Outcome]) -> list[str]:
            policy = str(deps[0].run_dir.relative_to(self.ws) / "policy")
            return [w.replace("outputs/.../policy", policy) for w in words]

        def check(outcome: Outcome) -> None:
            result = json.loads((self.ws / out / "deploy.json").read_text())
            assert result["ticks"] == 10 and result["stopped"] is None, result

        return Job(after=[source], argv=argv, check=check)

    def _report(self, text: str) -> Job:
        """The report on the real sweep (multirun/<date>/<time>, multirun/) or on every run under outputs/."""
        words = argv_of(concrete(text))
        root = words[3]
        out = words[words.index("-o") + 1] if "-o" in words else f"{root.rstrip('/')}/report"
        after = [c.text for c in of_kind("sweep")[:1]]
        if root.startswith("outputs"):
            after = sorted({c.text for c in of_kind("train")})
        assert after, f"{text}: nothing documented writes {root}"

        def check(outcome: Outcome) -> None:
            report = (self.ws / out / "report.md").read_text()
            assert "# OmniVLA evaluation report" in report, report[:2000]
            assert re.search(r": [1-9]\d* runs", report), report[:2000]  # it found the runs
            assert (self.ws / out / "report.json").is_file()

        return Job(after=after, argv=lambda deps: words, check=check)

    def _preview(self, text: str) -> Job:
        """Contact sheets of two frames of the main run's synthetic dataset."""
        words = [*argv_of(text), "--frames", "2", "--out", "preview", *self.tiny]

        def check(outcome: Outcome) -> None:
            assert (self.ws / "preview" / "preview_thermal.png").is_file(), outcome.stdout[-2000:]

        return Job(after=[PLAIN], argv=lambda deps: words, check=check)

    def _calibrate(self, text: str) -> Job:
        """A homography from 5 point pairs (the docstring's POINTS.yaml format) that a known one maps."""
        words = argv_of(text)
        points, output = self.ws / words[3], self.ws / words[5]

        def prepare() -> None:
            pairs = [
                [c, r, 20.0 * c + 3.0, 20.0 * r - 2.0]
                for c, r in [(1, 1), (30, 1), (30, 22), (1, 22), (15, 9)]
            ]
            points.write_text(yaml.safe_dump({"sensor_hw": [24, 32], "image_hw": [480, 640], "pairs": pairs}))

        def check(outcome: Outcome) -> None:
            assert "reprojection error" in outcome.stdout, outcome.stdout
            assert "homography" in yaml.safe_load(output.read_text())

        return Job(argv=lambda deps: words, prepare=prepare, check=check)

    def _precompute(self, text: str) -> Job:
        """`<train overrides>`: the main run's tiny data; the output goes into the workspace."""
        words = argv_of(text.replace("<train overrides>", shlex.join(self.tiny)))
        words += ["--out", "precomputed"]

        def check(outcome: Outcome) -> None:
            assert "precomputed" in outcome.stdout and (self.ws / "precomputed" / "meta").is_dir(), (
                outcome.stdout[-2000:]
            )

        return Job(after=[PLAIN], argv=lambda deps: words, check=check)

    def _lerobot_view(self, text: str) -> Job:
        """`<train overrides>`: the main run's tiny data; PNG images (faster than encoding videos)."""
        words = [*argv_of(text.replace("<train overrides>", shlex.join(self.tiny))), "--images"]
        out = self.ws / words[words.index("--out") + 1]

        def check(outcome: Outcome) -> None:
            assert "lerobot-train --dataset.repo_id=" in outcome.stdout, outcome.stdout[-2000:]
            features = json.loads((out / "meta" / "info.json").read_text())["features"]
            assert "observation.images.thermal" in features and "observation.sensors.thermal" not in features

        return Job(after=[PLAIN], argv=lambda deps: words, check=check)

    def _view(self, text: str) -> Job:
        """`<train overrides>`: the main run's tiny data; the recording goes into the workspace."""
        words = argv_of(text.replace("<train overrides>", shlex.join(self.tiny)))
        recording = self.ws / words[words.index("--save") + 1]

        def check(outcome: Outcome) -> None:
            assert recording.is_file() and recording.stat().st_size > 0, outcome.stdout[-2000:]

        return Job(after=[PLAIN], argv=lambda deps: words, check=check)


@pytest.fixture(scope="module")
def runner(request, tiny_overrides, tmp_path_factory) -> Iterator[Runner]:
    """Starts every selected run-for-real command in the background (the longest chains first)."""
    r = Runner(tmp_path_factory.mktemp("docs_workspace"), tiny_overrides)
    selected = [
        item.callspec.params["cmd"].text
        for item in request.session.items
        if getattr(item, "originalname", "") == "test_documented_command_runs"
    ]
    first = [PLAIN, *(t for t in selected if "data=mujoco" in t), *(c.text for c in of_kind("sweep"))]
    for text in dict.fromkeys([*(t for t in first if t in selected), *selected]):
        r.submit(text)
    yield r
    r.close()


RUN_KINDS = (
    "sweep",
    "train",
    "evaluate",
    "record",
    "record_arm",
    "train_recorded",
    "deploy",
    "report",
    "preview",
    "calibrate",
    "precompute",
    "lerobot_view",
    "view",
    "bare",
)


@pytest.mark.parametrize("cmd", of_kind(*RUN_KINDS), ids=ids(of_kind(*RUN_KINDS)))
def test_documented_command_runs(cmd, runner):
    """The documented command, with tiny settings appended, exits 0 and writes what the docs say."""
    job, outcome = runner.result(cmd.text)
    assert outcome.returncode == 0, f"{cmd}\n{outcome.report()}"
    try:
        job.check(outcome)
    except (AssertionError, OSError, ValueError, KeyError) as exc:
        pytest.fail(f"{cmd}: ran, but {type(exc).__name__}: {exc}\n{outcome.report()}")
