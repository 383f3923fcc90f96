"""Stage ``report``: one page per pipeline run, ``<run_dir>/report/index.html`` and its Markdown twin ``report.md``.

Assembles what the other stages wrote: configuration and wall times, training curves, velocity tracking and
torque plots (Fig. 2–5), roll-out torque distributions, cost maps with BO and grid points (Fig. 6), the Table I
equivalent, the optimiser comparison, the maximum-velocity table and curve, the COT figures (Fig. 7–8) and the
closed-loop design check, with the paper's numbers beside ours. Missing parts are listed as not run. Figures are
copied into ``report/figures/`` so that the directory is self-contained.
"""

from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.paths import RunPaths
from legged_design.rl import SELECTION_FILE
from legged_design.stages.common import stage_main

PAPER_TABLE_NOTE = "Paper (Table I) reports k* = −K (negative) and q0* per joint group."


class _Doc:
    """Builds the HTML and the Markdown versions side by side."""

    def __init__(self, root: Path, out: Path) -> None:
        self.root, self.out = root.resolve(), out
        self.html: list[str] = []
        self.md: list[str] = []
        (out / "figures").mkdir(parents=True, exist_ok=True)

    def h(self, level: int, text: str) -> None:
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")
        self.md.append(f"{'#' * level} {text}\n")

    def p(self, text: str) -> None:
        self.html.append(f"<p>{html.escape(text)}</p>")
        self.md.append(text + "\n")

    def missing(self, what: str, how: str) -> None:
        self.p(f"Not run yet: {what} (`{how}`).")

    def table(self, header: list[str], rows: list[list[Any]]) -> None:
        def fmt(v: Any) -> str:
            if isinstance(v, float):
                return "–" if v != v else f"{v:.4g}"  # NaN: no value (e.g. a gain over a 0 m/s baseline)
            return "–" if v is None else str(v)

        cells = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
        self.html.append(f"<table><thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>")
        self.md.append("| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
                       + "".join("| " + " | ".join(fmt(c) for c in r) + " |\n" for r in rows))

    def figure(self, path: Path, caption: str) -> None:
        if not path.is_file():
            return
        name = self._name(path)
        shutil.copyfile(path, self.out / "figures" / name)
        self.html.append(f'<figure><img src="figures/{name}" alt="{html.escape(caption)}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        self.md.append(f"![{caption}](figures/{name})\n")

    def _name(self, path: Path) -> str:
        path = path.resolve()
        try:
            return "_".join(path.relative_to(self.root).parts)
        except ValueError:
            return path.name

    def link(self, path: Path, text: str) -> None:
        if path.is_file():
            name = self._name(path)
            shutil.copyfile(path, self.out / "figures" / name)
            self.html.append(f'<p><a href="figures/{name}">{html.escape(text)}</a></p>')
            self.md.append(f"[{text}](figures/{name})\n")


def _load(path: Path) -> Any:
    return json.loads(path.read_text()) if path.is_file() else None


def _training_curves(root: Path, out: Path) -> Path | None:
    from legged_design.analysis.plots import plot_training_curves

    # one band per recipe, seeds pooled: retrain/pea_s0..2 -> "retrain/pea" (n = 3)
    runs: dict[str, list[list[dict]]] = {}
    for progress in sorted(root.glob("**/progress.jsonl")):
        label = re.sub(r"_s\d+$", "", str(progress.parent.relative_to(root)))
        runs.setdefault(label, []).append(
            [json.loads(line) for line in progress.read_text().splitlines() if line.strip()])
    if not runs:
        return None
    return plot_training_curves(runs, "mean_episode_reward", out / "training_curves.png", "mean episode reward",
                                x_key="iteration")


def _spring_label(design_file: str | None) -> str:
    """A roll-out's spring for the table: none, or the design directory it came from (``mass_1``)."""
    return "none" if not design_file else str(Path(design_file).parent.name)


def build_report(cfg: DictConfig) -> Path:
    paths = RunPaths.of(cfg)
    paths.root.mkdir(parents=True, exist_ok=True)
    root, out = paths.root, paths.report
    doc = _Doc(root, out)
    doc.h(1, f"legged_design run '{cfg.name}'")
    pipeline = _load(paths.pipeline_state)
    doc.p(f"Preset {cfg.preset}; control type {cfg.control.type}; {cfg.env.num_envs} environments; "
          f"{cfg.train.max_iterations} training iterations; "
          f"policy at {1 / (cfg.env.sim_dt * cfg.env.decimation):.0f} Hz.")
    if pipeline:
        doc.table(["stage", "wall time [s]", "finished"],
                  [[k, v["wall_time_s"], v.get("finished")] for k, v in pipeline["stages"].items()])

    # ------------------------------------------------------------------ training
    doc.h(2, "1. Training")
    summary = _load(paths.train / "summary.json")
    if summary:
        doc.p(f"{summary['iterations']} iterations, {summary['env_steps']:,} environment steps, "
              f"{summary['wall_time_s']:.0f} s wall time on this machine.")
        curves = _training_curves(root, paths.report)
        if curves:
            doc.figure(curves, "Mean episode reward per iteration (all training runs of this directory)")
    else:
        doc.missing("training", "make train")
    selections = sorted(root.rglob(SELECTION_FILE))
    if selections:
        doc.h(3, "Which checkpoint each policy uses")
        doc.p("Judged on held-out episodes (README, 'Which checkpoint a stage loads'): the latest candidate with "
              "at most the bound of falls on every command, else the one that falls least; a fine-tune's initial "
              "weights are judged last.")
        rows = []
        for sel in selections:
            k = json.loads(sel.read_text())
            chosen = next(c for c in k["candidates"] if c["checkpoint"] == k["checkpoint"])
            uses = k["checkpoint"]
            if "source" in chosen:  # a fine-tune that kept its initial weights: say whose they are
                src = Path(chosen["source"])
                uses += f" (initial: {src.parent.name}/{src.name})"
            rows.append([str(sel.parent.relative_to(root)), k["protocol"]["added_mass"], uses,
                         k["newest"], "yes" if k["meets_rule"] else "no",
                         ", ".join(f"{c} {f:.0%}" for c, f in chosen["fall_rate"].items())])
        doc.table(["policy", "judged at [kg]", "uses", "newest", "meets the bound", "falls of the one used"], rows)
    ev = _load(paths.train / "eval.json")
    if ev:
        doc.h(3, "Walking evaluation (Fig. 2–5)")
        doc.table(["vx cmd", "yaw cmd", "vx mean", "|vx err|", "yaw mean", "falls", "base z", "τ p99"],
                  [[c["vx_cmd"], c["yaw_cmd"], c["vx_mean"], c["vx_abs_error"], c["yaw_mean"], c["fall_rate"],
                    c["base_height_mean"], c["torque_abs_p99"]] for c in ev["commands"]])
        for f in ev.get("figures", []):
            path = Path(f) if Path(f).is_file() else paths.train / "figures" / Path(f).name  # run dir moved
            doc.figure(path, path.stem.replace("_", " "))
        if ev.get("video"):
            doc.link(Path(ev["video"]), "video of one robot (MP4)")

    # ------------------------------------------------------------------ roll-outs
    doc.h(2, "2. Roll-outs at added base mass")
    ro = _load(paths.rollouts / "summary.json")
    if ro:
        doc.table(["added mass [kg]", "walked with the spring of", "falls", "vx mean",
                   "share of motor samples at the limit", "max of motor |τ| [N·m]"],
                  [[m, _spring_label(s.get("spring_design")), s["fall_rate"], s.get("vx_mean"),
                    s.get("fraction_at_motor_limit"), s["torque_abs_max"]] for m, s in ro["masses"].items()])
        doc.figure(paths.rollouts / "torque_distributions.png", "Recorded motor torque per joint and added mass")
    else:
        doc.missing("roll-outs", "make rollout")

    # ------------------------------------------------------------------ design
    doc.h(2, "3. PEA design by Bayesian optimisation (Table I, Fig. 6)")
    table_md = paths.design / "table1.md"
    if table_md.is_file():
        doc.p(PAPER_TABLE_NOTE)
        text = table_md.read_text()
        doc.html.append("<pre>" + html.escape(text) + "</pre>")
        doc.md.append(text + "\n")
    else:
        doc.missing("design optimisation", "make optimize")
    for theta in sorted(paths.design.glob("mass_*/theta.json")):
        doc.figure(theta.parent / "cost_maps.png", f"Cost maps, {theta.parent.name} (BO green, grid optimum red)")
    compare = _load(paths.design / "compare.json")
    if compare:
        doc.h(3, "Optimiser comparison")
        doc.p(f"Dense reference optimum J* = {compare['reference']['cost']:.4f}; target within 1 %: "
              f"{compare['target_1pct']:.4f}; {compare['seeds']} seeds, budget {compare['budget']} "
              f"({compare['num_initial']} Latin-hypercube points first).")
        rows = [[m, v.get("evals_to_1pct_median"), f"{v.get('seeds_reaching_1pct')}/{compare['seeds']}",
                 v.get("best_at_budget_median"), v.get("regret_at_budget_median"), v.get("wall_s_per_seed_median")]
                for m, v in compare["methods"].items()]
        doc.table(["method", "evaluations to 1 % (median)", "seeds reaching 1 %", "best J at budget (median)",
                   "regret at budget (median)", "wall s per seed"], rows)
        timing = {m: t for m, t in compare.get("bo_iteration_seconds", {}).items() if t}
        if timing:
            doc.table(["model", "n", "fit [s]", "acquisition [s]", "s per BO iteration"],
                      [[m, t.get("n"), t.get("fit_s"), t.get("acq_s"), t.get("total_s")]
                       for m, ts in timing.items() for t in ts])
        for fig in sorted([*paths.design.glob("compare*.png"), *paths.design.glob("convergence*.png")]):
            doc.figure(fig, "Best J vs evaluations (median, quartiles over seeds)")

    # ------------------------------------------------------------------ velocity
    doc.h(2, "4. Maximum forward velocity, PEA vs baseline")
    vel = _load(paths.eval / "velocity.json")
    if vel:
        rows = []
        for r in vel["table"]:
            row = [r["added_mass"]]
            for v in ("baseline", "pea"):
                row += [r.get(v, {}).get("max_velocity_mean"), r.get(v, {}).get("ci95"), r.get(v, {}).get("seeds")]
            paired = r.get("gain_percent_paired", {})
            rows.append(row + [r.get("gain_percent"), paired.get("mean"), paired.get("ci95")])
        doc.table(["mass [kg]", "baseline [m/s]", "± 95 %", "seeds", "PEA [m/s]", "± 95 %", "seeds", "gain %",
                   "paired gain %", "± 95 %"], rows)
        censored = sum(r.get(v, {}).get("censored_seeds", 0) for r in vel["table"] for v in ("baseline", "pea"))
        if censored:
            doc.p(f"Warning: {censored} policy sweeps still walked at the top command "
                  f"{vel['protocol']['v_max']} m/s; their maxima are lower bounds (raise velocity.v_max).")
        p = vel["paper"]
        doc.p(f"Paper: {p['baseline_m_s']} → {p['pea_m_s']} m/s (+{p['gain_percent']} %), the baseline at no added "
              "mass, the PEA policy's mass not stated; converged curriculum velocities after 10 000 iterations. "
              "Ours: the sweep protocol above (95 % CI with Student t over seeds; paired: seed s against seed s).")
        doc.figure(paths.eval / "velocity.png", "Measured vs commanded forward velocity")
    else:
        doc.missing("velocity protocol", "make velocity")

    # ------------------------------------------------------------------ payload and its physics ceiling
    doc.h(2, "4b. Payload: capacity and the quasi-static ceiling")
    payload = _load(paths.eval / "payload.json")
    if payload:
        rows = []
        for variant, v in payload["variants"].items():
            rows.append([variant, v["capacity_kg"]["mean"], v["capacity_kg"]["ci95"], v["capacity_kg"]["seeds"]]
                        + [v["per_command"][c]["capacity_kg"]["mean"] for c in payload["protocol"]["commands"]])
        doc.table(["variant", "capacity [kg]", "± 95 %", "seeds",
                   *[f"{c} [kg]" for c in payload["protocol"]["commands"]]], rows)
        proto = payload["protocol"]
        doc.p(f"Capacity: the largest added mass up to which at most {100 * proto['max_fall_rate']:g} % of "
              f"{proto['num_envs']} robots fall, for each of {', '.join(proto['required'])}; design mass "
              f"{payload['design_mass']:g} kg.")
        doc.figure(paths.eval / "payload.png", "Fall rate against added mass per command (PEA solid, baseline dashed)")
    else:
        doc.missing("payload capacity", "make payload")
    statics = _load(paths.eval / "statics.json")
    if statics:
        doc.figure(paths.eval / "statics.png", "Least peak motor torque that holds a stance, per added mass")
    else:
        doc.missing("quasi-static ceiling", "make statics")

    # ------------------------------------------------------------------ COT
    doc.h(2, "5. Cost of transport (Fig. 7–8)")
    cot = _load(paths.eval / "cot.json")
    if cot:
        doc.p(f"Turning points (lowest mass from which PEA stays below the baseline) per velocity: "
              f"{json.dumps(cot['turning_points'])}; paper: {json.dumps(cot['paper_turning_points'])}.")
        doc.figure(paths.eval / "cot.png", "COT, positive COT and electrical COT against added mass")
    else:
        doc.missing("cost of transport", "make cot")
    closed = _load(paths.eval / "closed_loop.json")
    doc.h(2, "6. Closed-loop design check")
    if closed:
        doc.p(f"J of the design {closed['design']} measured in closed loop (the motor torque the policy really "
              f"produced with the springs acting): the policy the design was optimised on at "
              f"+{closed['added_mass']:g} kg, beside the replay prediction J = "
              f"{closed['replay_prediction']['cost']:.4g}, and the retrained policies at each listed mass (a policy "
              "that falls covers only the samples before its fall).")
        rows = [[f"unchanged policy, {k}", v["cost"], v["robust_max"], v["energy"], v["fall_rate"]]
                for k, v in closed["unchanged_policy"].items()]
        retrained = closed.get("retrained_policies", {})
        if "retrained_summary" in closed:  # {mass: {policy: parts}}
            rows += [[f"retrained {k}, +{float(m):g} kg", v["cost"], v["robust_max"], v["energy"], v["fall_rate"]]
                     for m, at_mass in retrained.items() for k, v in at_mass.items()]
        else:  # written before the per-mass layout
            rows += [[f"retrained {k}", v["cost"], v["robust_max"], v["energy"], v["fall_rate"]]
                     for k, v in retrained.items()]
        for m, variants in closed.get("retrained_summary", {}).items():
            rows += [[f"mean of {variant}, +{float(m):g} kg", *(st[key][0] for key in ("cost", "robust_max",
                      "energy", "fall_rate"))] for variant, st in variants.items()]
        doc.table(["policy, spring", "J", "robust max of τ_m [N·m]", "energy E [W]", "fall rate"], rows)
    else:
        doc.missing("closed-loop check", "make closed-loop")
    loops = sorted(paths.design.glob("mass_*_closed_loop/theta.json"))
    if loops:
        doc.h(3, "BO on the closed-loop objective")
        rows = []
        for path in loops:
            d = json.loads(path.read_text())
            rows.append([d.get("added_mass"), d.get("cost"), d.get("evaluations"),
                         *[d[g]["stiffness"] for g in ("hip_roll", "hip_pitch", "knee")],
                         *[d[g]["rest_angle"] for g in ("hip_roll", "hip_pitch", "knee")]])
        doc.table(["mass [kg]", "best closed-loop J", "evaluations", "K hr", "K hp", "K kn", "q0 hr", "q0 hp",
                   "q0 kn"], rows)

    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
             "text-align:right}img{max-width:100%}figure{margin:1em 0}figcaption{color:#555;font-size:90%}"
             "pre{background:#f6f6f6;padding:8px;overflow-x:auto}")
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>legged_design {html.escape(cfg.name)}"
            f"</title><style>{style}</style></head><body>" + "\n".join(doc.html) + "</body></html>")
    (out / "index.html").write_text(page)
    (out / "report.md").write_text("\n".join(doc.md))
    print(f"[report] {out / 'index.html'}")
    return out / "index.html"


@stage_main
def main(cfg: DictConfig) -> None:
    """Assemble the run's report: ``python -m legged_design.stages.report``."""
    build_report(cfg)


if __name__ == "__main__":
    main()
