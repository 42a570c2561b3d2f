"""``python -m omnivla.eval.report <multirun or outputs dir> [-o DIR]``: the paper's tables from runs.

Every training run under the folder (a folder with ``.hydra/config.yaml``) is read: its overrides
(``.hydra/overrides.yaml``), ``metrics.json``, ``eval/summary.json`` (written when the run had ``eval:``)
or ``FAILED.txt``. Runs are grouped by ``experiment_name``; inside a group the rows are the override values
that differ between runs (representation, backbone, adapt.init, data.episodes_per_task, ...) and the columns
are the evaluated tasks, so the tables are laid out like the paper's: success rate and task score per task
with their average (Tables I and II), stage 1 / stage 2 rates per task (Table III). Runs that differ only in
a seed are averaged. Output: ``report.md``, ``report.json`` and PNG plots (``omnivla.plots``, matplotlib:
a bar chart per experiment; success against a numeric swept value such as ``data.episodes_per_task``, as in
Fig. 6).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from omnivla.eval.metrics import METRIC_KEYS
from omnivla.plots import save_png, success_bars, success_lines

# Overrides that pick the task (the column) rather than the method (the row).
TASK_KEYS = frozenset({"sensor", "data.tasks", "data.shift", "eval.task", "eval.shift"})
# Replicates: averaged into one cell.
SEED_KEYS = frozenset({"seed", "data.seed", "eval.seed"})
# Where things are or how they ran, not what was compared (adapt.init names the pretrained policies).
IGNORED_KEYS = frozenset({"experiment", "data.dir", "data.root", "ckpt_path", "init_from", "run_name"})
IGNORED_PREFIXES = ("hydra.", "hydra/", "adapt.pretrained.", "logger", "trainer.devices", "train.num_workers")
# Folders inside a run that never hold another run: not walked.
RUN_PARTS = frozenset({"policy", "checkpoints", "csv", "wandb", "eval", "videos", "trials", ".hydra"})

TASK_ORDER = ("thermal", "mmwave", "acoustic", "pick_place")
TASK_NAMES = {"thermal": "Thermal", "mmwave": "mmWave", "acoustic": "Acoustic", "pick_place": "Pick-place"}
VALUE_ORDER = {
    "representation": ("rgb", "raw", "masked"),
    "backbone": ("smolvla", "pi0"),
    "adapt.init": ("base", "pretrained"),
}
VALUE_LABELS = {
    "representation": {"rgb": "VLA-RGB", "raw": "VLA-RAW", "masked": "OmniVLA"},
    "backbone": {"smolvla": "SmolVLA", "pi0": "Pi0"},
}
# Table III's rows: (init, representation) as the paper names them.
METHOD_LABELS = {
    ("base", "masked"): "OmniVLA-Base",
    ("base", "raw"): "VLA-RAW-Base",
    ("pretrained", "raw"): "Pretrained VLA-RAW",
    ("pretrained", "masked"): "Pretrained OmniVLA",
}
KEY_PRIORITY = ("adapt.init", "backbone", "representation")
#: a run's status: evaluated, failed (FAILED.txt), trained without eval, or unfinished
STATUSES = ("ok", "failed", "no_eval", "incomplete")


class NoRunsError(FileNotFoundError):
    """The folder holds no training run."""


@dataclass
class Run:
    path: Path
    experiment: str
    overrides: dict[str, str]
    choices: dict[str, str]
    config: Any
    status: str  # ok (evaluated) | failed | no_eval | incomplete
    summary: dict[str, dict[str, float]] | None = None
    metrics: dict[str, float] | None = None
    error: str | None = None

    def value(self, key: str) -> str:
        """The run's setting for ``key``: its override, its group choice, or its config value."""
        if key in self.overrides:
            return self.overrides[key]
        if key in self.choices:
            return self.choices[key]
        try:
            found = OmegaConf.select(self.config, key, default=None)
        except Exception:  # an interpolation that only resolves inside Hydra
            return "?"
        return "-" if found is None else _plain(found)


def _plain(value: Any) -> str:
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    return str(value)


def parse_overrides(lines: Sequence[str]) -> dict[str, str]:
    """``["+a.b=1", "sensor=all"]`` -> ``{"a.b": "1", "sensor": "all"}`` (deletions ``~key`` are skipped)."""
    out = {}
    for line in lines:
        line = str(line)
        if line.startswith("~") or "=" not in line:
            continue
        key, value = line.split("=", 1)
        out[key.lstrip("+")] = value
    return out


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else "(empty FAILED.txt)"


def load_run(path: Path) -> Run | None:
    """A training run's record; None for other Hydra folders (evaluate.py's runs)."""
    hydra_dir = path / ".hydra"
    config = OmegaConf.load(hydra_dir / "config.yaml")
    if "train" not in config or "backbone" not in config:
        return None
    overrides = (
        OmegaConf.load(hydra_dir / "overrides.yaml") if (hydra_dir / "overrides.yaml").exists() else []
    )
    choices: dict[str, str] = {}
    if (hydra_dir / "hydra.yaml").exists():
        runtime = OmegaConf.load(hydra_dir / "hydra.yaml").hydra.get("runtime", {})
        choices = {
            str(k): str(v)
            for k, v in OmegaConf.to_container(runtime.get("choices", {})).items()
            if not str(k).startswith("hydra/") and v is not None
        }
    experiment = config.get("experiment_name") or "runs"
    metrics_file, summary_file, failed_file = (
        path / "metrics.json",
        path / "eval" / "summary.json",
        path / "FAILED.txt",
    )
    metrics = json.loads(metrics_file.read_text()) if metrics_file.exists() else None
    run = Run(path, str(experiment), parse_overrides(list(overrides)), choices, config, "incomplete")
    run.metrics = metrics
    if failed_file.exists():
        run.status, run.error = "failed", _last_line(failed_file.read_text())
    elif summary_file.exists():
        run.status, run.summary = "ok", json.loads(summary_file.read_text())
    elif metrics is not None:
        run.status = "no_eval"
    return run


def find_runs(root: str | Path) -> list[Run]:
    """Every training run under ``root`` (``root`` itself may be one), in path order."""
    root = Path(root).expanduser()
    if not root.is_dir():
        raise NoRunsError(f"{root} is not a folder (give a multirun/... or outputs/... folder)")
    runs = []
    for dirpath, dirnames, _ in os.walk(root):
        here = Path(dirpath)
        if (here / ".hydra" / "config.yaml").is_file():
            run = load_run(here)
            if run is not None:
                runs.append(run)
        dirnames[:] = sorted(d for d in dirnames if d not in RUN_PARTS)
    if not runs:
        raise NoRunsError(
            f"no training runs under {root}: a run is a folder with .hydra/config.yaml, as "
            f"`python train.py` (or -m for a multirun) writes"
        )
    return sorted(runs, key=lambda r: str(r.path))


def _ignored(key: str) -> bool:
    return key in IGNORED_KEYS or key.startswith(IGNORED_PREFIXES)


def row_keys(runs: Sequence[Run]) -> list[str]:
    """The override keys whose values differ between the runs: what the experiment compares."""
    keys: list[str] = []
    for run in runs:
        keys += [k for k in run.overrides if k not in keys]
    varying = [
        k
        for k in keys
        if not _ignored(k) and k not in TASK_KEYS | SEED_KEYS and len({r.value(k) for r in runs}) > 1
    ]
    numeric = [k for k in varying if all(_number(r.value(k)) is not None for r in runs)]
    ranked = sorted(
        (k for k in varying if k not in numeric),
        key=lambda k: KEY_PRIORITY.index(k) if k in KEY_PRIORITY else len(KEY_PRIORITY),
    )
    return ranked + numeric


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _sort_key(key: str, value: str) -> tuple:
    order = VALUE_ORDER.get(key, ())
    if value in order:
        return (0, order.index(value), "")
    number = _number(value)
    return (1, number, "") if number is not None else (2, 0.0, value)


def row_label(params: dict[str, str]) -> str:
    """Paper names where there are some (VLA-RGB, OmniVLA, SmolVLA, Pretrained OmniVLA, 25 demos)."""
    params = dict(params)
    parts = []
    if "adapt.init" in params and "representation" in params:
        method = METHOD_LABELS.get((params["adapt.init"], params["representation"]))
        if method:
            parts.append(method)
            params.pop("adapt.init"), params.pop("representation")
    for key, value in params.items():
        if key in VALUE_LABELS and value in VALUE_LABELS[key]:
            parts.append(VALUE_LABELS[key][value])
        elif key == "data.episodes_per_task":
            parts.append(f"{value} demos")
        else:
            parts.append(f"{key}={value}")
    return ", ".join(parts) or "all runs"


def _mean(values: Sequence[float]) -> float:
    return sum(values) / len(values)


def task_columns(runs: Sequence[Run]) -> list[str]:
    tasks = {t for r in runs for t in (r.summary or {}) if t != "all"}
    return [t for t in TASK_ORDER if t in tasks] + sorted(tasks - set(TASK_ORDER))


def run_tasks(run: Run) -> list[str]:
    """The tasks a run was to be evaluated on: its eval.task, else its sensors (``task: auto``)."""
    task = OmegaConf.select(run.config, "eval.task", default=None)
    if isinstance(task, str) and task not in ("auto", "all"):
        return [task]
    if OmegaConf.is_list(task):
        return [str(t) for t in task]
    sensors = OmegaConf.select(run.config, "sensor", default=None)
    return [str(name) for name in sensors] if OmegaConf.is_dict(sensors) else []


def experiment_table(runs: Sequence[Run]) -> dict[str, Any]:
    """Rows (the compared settings) x task columns, each cell the mean over the runs in it."""
    evaluated = [r for r in runs if r.status == "ok"]
    keys = row_keys(evaluated or runs)  # a failed run's extra override does not split the table
    tasks = task_columns(evaluated)
    rows: dict[tuple[str, ...], dict[str, Any]] = {}
    for run in evaluated:
        values = tuple(run.value(k) for k in keys)
        row = rows.setdefault(values, {"params": dict(zip(keys, values, strict=True)), "runs": []})
        row["runs"].append(run)
    # a cell whose training or evaluation failed (or never finished) is shown as such, never dropped
    unfinished: dict[tuple[str, ...], dict[str, str]] = {}
    for run in runs:
        if run.status in ("failed", "incomplete"):
            values = tuple(run.value(k) for k in keys)
            rows.setdefault(values, {"params": dict(zip(keys, values, strict=True)), "runs": []})
            for task in run_tasks(run) or tasks:
                unfinished.setdefault(values, {})[task] = run.status
                if task not in tasks:
                    tasks.append(task)
    out_rows = []
    for values in sorted(rows, key=lambda vs: [_sort_key(k, v) for k, v in zip(keys, vs, strict=True)]):
        row = rows[values]
        cells = {}
        for task in tasks:
            found = [r.summary[task] for r in row["runs"] if task in r.summary]
            if not found:
                continue
            cells[task] = {m: _mean([f[m] for f in found]) for m in METRIC_KEYS if all(m in f for f in found)}
            cells[task] |= {"trials": sum(int(f.get("trials", 0)) for f in found), "runs": len(found)}
        failed = {t: status for t, status in unfinished.get(values, {}).items() if t not in cells}
        average = {  # none for a row with a failed cell: it would average the other tasks only
            m: _mean([c[m] for c in cells.values()])
            for m in METRIC_KEYS
            if cells and not failed and all(m in c for c in cells.values())
        }
        out_rows.append(
            {
                "label": row_label(row["params"]),
                "params": row["params"],
                "cells": cells,
                "failed": failed,
                "average": average,
                "run_dirs": [str(r.path) for r in row["runs"]],
            }
        )
    x_key = next((k for k in keys if all(_number(r.value(k)) is not None for r in evaluated)), None)
    fixed = {
        k: v
        for k, v in (evaluated or runs)[0].choices.items()
        if k != "experiment" and all(r.choices.get(k) == v for r in evaluated or runs)
    }
    return {
        "row_keys": keys,
        "tasks": tasks,
        "rows": out_rows,
        "x_key": x_key if x_key and len({r.value(x_key) for r in evaluated}) > 1 else None,
        "fixed": fixed,
        "trials": sorted({c["trials"] // c["runs"] for row in out_rows for c in row["cells"].values()}),
        "counts": {s: sum(r.status == s for r in runs) for s in STATUSES},
    }


def build_report(runs: Sequence[Run], root: str | Path) -> dict[str, Any]:
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(run.experiment, []).append(run)
    return {
        "root": str(root),
        "experiments": {name: experiment_table(group) for name, group in groups.items()},
        "runs": [
            {
                "path": str(r.path),
                "experiment": r.experiment,
                "status": r.status,
                "overrides": r.overrides,
                "error": r.error,
                "metrics": r.metrics,
            }
            for r in runs
        ],
    }


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _task_name(task: str) -> str:
    return TASK_NAMES.get(task, task)


def main_table(table: dict[str, Any]) -> str:
    """Table I / II layout: success rate per task and average, then task score per task and average."""
    tasks = table["tasks"]
    names = [*map(_task_name, tasks), "Average"]
    head = " / ".join(table["row_keys"]) or "runs"
    lines = [
        f"| {head} | "
        + " | ".join(f"{n} SR" for n in names)
        + " | "
        + " | ".join(f"{n} score" for n in names)
        + " |",
        "| --- |" + " ---: |" * (2 * len(names)),
    ]
    for row in table["rows"]:
        cells = [row["cells"].get(t) for t in tasks] + [row["average"] or None]
        failed = [*(row.get("failed", {}).get(t) for t in tasks), None]
        rates = [
            _pct(c["success_rate"]) if c and "success_rate" in c else (f or "–")
            for c, f in zip(cells, failed, strict=True)
        ]
        scores = [
            f"{c['task_score']:.2f}" if c and "task_score" in c else (f or "–")
            for c, f in zip(cells, failed, strict=True)
        ]
        lines.append(f"| {row['label']} | " + " | ".join(rates + scores) + " |")
    return "\n".join(lines)


def _header(head: str, columns: Sequence[str]) -> list[str]:
    """A markdown table's heading and separator: a label column, then right-aligned value columns."""
    return [f"| {head} | " + " | ".join(columns) + " |", "| --- |" + " ---: |" * len(columns)]


STAGE_COLUMNS = {"stage1_rate": "stage 1", "stage2_rate": "stage 2", "manipulation_rate": "manipulation"}


def stage_table(table: dict[str, Any]) -> str:
    """Table III layout: stage 1 (right object) and stage 2 (task done) rates per task, and the manipulation
    rate (the motion done on whichever candidate was grasped: near the expert's for a policy that learned
    the motion, whatever its choice)."""
    tasks = table["tasks"]
    head = " / ".join(table["row_keys"]) or "runs"
    columns = [f"{_task_name(t)} {name}" for t in tasks for name in STAGE_COLUMNS.values()]
    lines = _header(head, columns)
    for row in table["rows"]:
        values = []
        for task in tasks:
            cell = row["cells"].get(task)
            values += [_pct(cell[m]) if cell and m in cell else "–" for m in STAGE_COLUMNS]
        lines.append(f"| {row['label']} | " + " | ".join(values) + " |")
    return "\n".join(lines)


def markdown(report: dict[str, Any], plots: dict[str, list[str]]) -> str:
    runs = report["runs"]
    count = {s: sum(r["status"] == s for r in runs) for s in STATUSES}
    out = [
        "# OmniVLA evaluation report",
        "",
        f"`{report['root']}`: {len(runs)} runs — {count['ok']} evaluated, {count['failed']} failed, "
        f"{count['no_eval']} without evaluation, {count['incomplete']} incomplete.",
        "SR: success rate (stage 2 done); task score: 0.5 for the right object + 0.5 for the manipulation; "
        "Average: the mean over the task columns.",
    ]
    for name, table in report["experiments"].items():
        out += ["", f"## {name}", ""]
        counts = table["counts"]
        info = [f"{sum(counts.values())} runs ({counts['ok']} evaluated)"]
        if table["row_keys"]:
            info.append(f"rows: {', '.join(table['row_keys'])}")
        if table["trials"]:
            info.append(f"trials per task: {', '.join(map(str, table['trials']))}")
        if table["fixed"]:
            info.append("fixed: " + ", ".join(f"{k}={v}" for k, v in table["fixed"].items()))
        out.append("; ".join(info) + ".")
        if not table["rows"]:
            out += ["", "No evaluated run (eval/summary.json) in this experiment."]
            continue
        out += ["", "Success rate and task score:", "", main_table(table), ""]
        if name in PAPER_TABLES:
            caption, paper = PAPER_TABLES[name]
            out += [f"The paper's numbers ({caption}):", "", paper, ""]
        out += ["Per-stage success rate:", "", stage_table(table)]
        for png in plots.get(name, []):
            out += ["", f"![{name}]({png})"]
    listed = [
        ("Failed runs", "failed", lambda r: f"- `{r['path']}`: {r['error']}"),
        (
            "Runs without evaluation",
            "no_eval",
            lambda r: f"- `{r['path']}` (metrics.json, no eval/summary.json)",
        ),
        ("Incomplete runs", "incomplete", lambda r: f"- `{r['path']}` (no metrics.json: running or killed)"),
    ]
    for title, status, line in listed:
        chosen = [r for r in runs if r["status"] == status]
        if chosen:
            out += ["", f"## {title}", "", *map(line, chosen)]
    return "\n".join(out) + "\n"


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def _markdown(head: str, columns: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    return "\n".join([*_header(head, columns), *("| " + " | ".join(row) + " |" for row in rows)])


_MAIN_COLUMNS = [f"{t} {m}" for m in ("SR", "score") for t in ("Thermal", "mmWave", "Acoustic", "Average")]
_STAGE_COLUMNS = [f"{t} stage {s}" for t in ("Thermal", "mmWave", "Acoustic") for s in (1, 2)]
# The paper's tables (real SO-101, pretrained SmolVLA/Pi0, 50K steps, 25 trials per task), beside ours.
PAPER_TABLES = {
    "table1_representation": (
        "Table I",
        _markdown(
            "representation",
            _MAIN_COLUMNS,
            [
                ["VLA-RGB", "28%", "8%", "40%", "25%", "0.62", "0.34", "0.70", "0.55"],
                ["VLA-RAW", "52%", "68%", "48%", "56%", "0.74", "0.84", "0.62", "0.73"],
                ["OmniVLA", "80%", "84%", "88%", "84%", "0.91", "0.88", "0.92", "0.90"],
            ],
        ),
    ),
    "table2_backbone": (
        "Table II",
        _markdown(
            "backbone",
            _MAIN_COLUMNS,
            [
                ["SmolVLA", "80%", "84%", "88%", "84%", "0.91", "0.88", "0.92", "0.90"],
                ["Pi0", "68%", "60%", "64%", "64%", "0.84", "0.72", "0.82", "0.80"],
            ],
        ),
    ),
    "table3_adapt": (
        "Table III, stage 1 / stage 2",
        _markdown(
            "method",
            _STAGE_COLUMNS,
            [
                ["OmniVLA-Base", "100%", "24%", "56%", "40%", "76%", "16%"],
                ["Pretrained VLA-RAW", "76%", "84%", "52%", "76%", "60%", "92%"],
                ["Pretrained OmniVLA", "100%", "92%", "92%", "80%", "92%", "92%"],
            ],
        ),
    ),
}


def write_plots(report: dict[str, Any], out_dir: Path) -> dict[str, list[str]]:
    """Per experiment a grouped bar chart of success rates, and success against a numeric swept value."""
    written: dict[str, list[str]] = {}
    for name, table in report["experiments"].items():
        rows, tasks = table["rows"], table["tasks"]
        if not rows or not tasks:
            continue
        series = {}
        for row in rows:
            cells = [row["cells"].get(t) for t in tasks] + [row["average"]]
            series[row["label"]] = [c["success_rate"] if c and "success_rate" in c else None for c in cells]
        path = save_png(
            success_bars([*map(_task_name, tasks), "Average"], series, f"{name}: success rate"),
            out_dir / f"{_safe(name)}_success.png",
        )
        files = [path.name]
        x_key = table["x_key"]
        if x_key:
            panels: dict[str, dict[str, list[tuple[float, float]]]] = {}
            for task in tasks:
                lines = panels.setdefault(_task_name(task), {})
                for row in rows:
                    cell = row["cells"].get(task)
                    if cell and "success_rate" in cell:
                        others = {k: v for k, v in row["params"].items() if k != x_key}
                        point = (float(row["params"][x_key]), cell["success_rate"])
                        lines.setdefault(row_label(others), []).append(point)
            x_label = "demonstrations" if x_key == "data.episodes_per_task" else x_key
            path = save_png(
                success_lines(panels, x_label, name),
                out_dir / f"{_safe(name)}_success_vs_{_safe(x_key.rsplit('.', 1)[-1])}.png",
            )
            files.append(path.name)
        written[name] = files
    return written


def write_report(root: str | Path, out_dir: str | Path | None = None) -> Path:
    """report.md, report.json and the plots for every run under ``root``; returns report.md's path."""
    root = Path(root).expanduser()
    runs = find_runs(root)
    out = Path(out_dir) if out_dir is not None else root / "report"
    out.mkdir(parents=True, exist_ok=True)
    report = build_report(runs, root)
    plots = write_plots(report, out)
    report["plots"] = plots
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(markdown(report, plots))
    return out / "report.md"


def log_to_wandb(report_md: Path, mode: str, project: str = "omnivla") -> Path:
    """The report's plots (as images) and report.md into a wandb run of their own (``job_type=report``),
    beside the sweep's training runs; ``mode`` offline keeps it in ``<report>/wandb`` for ``wandb sync``."""
    import wandb

    out = report_md.parent
    run = wandb.init(
        project=project, name=f"report-{out.parent.name}", job_type="report", dir=str(out), mode=mode
    )
    try:
        run.log({f"report/{png.stem}": wandb.Image(str(png)) for png in sorted(out.glob("*.png"))})
        run.summary["report"] = report_md.read_text()
    finally:
        run.finish()
    return Path(run.dir)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m omnivla.eval.report", description=__doc__.split("\n")[0])
    parser.add_argument("root", help="a multirun/<date>/<time> folder, or outputs/ (searched recursively)")
    parser.add_argument("-o", "--out", default=None, help="report folder (default: <root>/report)")
    parser.add_argument(
        "--wandb", choices=("offline", "online"), default=None, help="also log the plots to a wandb run"
    )
    args = parser.parse_args(argv)
    try:
        path = write_report(args.root, args.out)
    except NoRunsError as exc:
        sys.exit(f"error: {exc}")
    print(path.read_text())
    print(f"written: {path} (+ report.json, plots)")
    if args.wandb:
        print(f"wandb ({args.wandb}): {log_to_wandb(path, args.wandb)}")


if __name__ == "__main__":
    main()
