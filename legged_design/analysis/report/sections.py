"""The report's sections, one per result file of the pipeline (registered on import, rendered in ``order``)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from legged_design.analysis.report.registry import SectionContext, report_section
from legged_design.rl import SELECTION_FILE

PAPER_TABLE_NOTE = "Paper (Table I) reports k* = −K (negative) and q0* per joint group."


@report_section("root", "pipeline.json", order=0)
def pipeline_stages(ctx: SectionContext) -> None:
    """Stages finished by the pipeline, with their wall times."""
    ctx.doc.table(["stage", "wall time [s]", "finished"],
                  [[k, v["wall_time_s"], v.get("finished")] for k, v in ctx.data["stages"].items()])


def training_curves(root: Path, out: Path) -> Path | None:
    """Mean episode reward per iteration of every training run under ``root``, one band per recipe with seeds
    pooled (``retrain/pea_s0..2`` -> ``retrain/pea``, n = 3); None without any."""
    from legged_design.analysis.plots import plot_training_curves

    runs: dict[str, list[list[dict]]] = {}
    for progress in sorted(root.glob("**/progress.jsonl")):
        label = re.sub(r"_s\d+$", "", str(progress.parent.relative_to(root)))
        runs.setdefault(label, []).append(
            [json.loads(line) for line in progress.read_text().splitlines() if line.strip()])
    if not runs:
        return None
    return plot_training_curves(runs, "mean_episode_reward", out / "training_curves.png", "mean episode reward",
                                x_key="iteration")


@report_section("train", "summary.json", order=10, heading=(2, "1. Training"), missing=("training", "make train"))
def training(ctx: SectionContext) -> None:
    s = ctx.data
    ctx.doc.p(f"{s['iterations']} iterations, {s['env_steps']:,} environment steps, "
              f"{s['wall_time_s']:.0f} s wall time on this machine.")
    curves = training_curves(ctx.paths.root, ctx.paths.report)
    if curves:
        ctx.doc.figure(curves, "Mean episode reward per iteration (all training runs of this directory)")


@report_section("root", f"**/{SELECTION_FILE}", order=11, heading=(3, "Which checkpoint each policy uses"))
def checkpoint_selection(ctx: SectionContext) -> None:
    ctx.doc.p("Judged on held-out episodes (README, 'Which checkpoint a stage loads'): the latest candidate with "
              "at most the bound of falls on every command, else the one that falls least; a fine-tune's initial "
              "weights are judged last.")
    rows = []
    for sel in ctx.files:
        k = json.loads(sel.read_text())
        chosen = next(c for c in k["candidates"] if c["checkpoint"] == k["checkpoint"])
        uses = k["checkpoint"]
        if "source" in chosen:  # a fine-tune that kept its initial weights: say whose they are
            src = Path(chosen["source"])
            uses += f" (initial: {src.parent.name}/{src.name})"
        rows.append([str(sel.parent.relative_to(ctx.paths.root)), k["protocol"]["added_mass"], uses,
                     k["newest"], "yes" if k["meets_rule"] else "no",
                     ", ".join(f"{c} {f:.0%}" for c, f in chosen["fall_rate"].items())])
    ctx.doc.table(["policy", "judged at [kg]", "uses", "newest", "meets the bound", "falls of the one used"], rows)


@report_section("train", "eval.json", order=12, heading=(3, "Walking evaluation (Fig. 2–5)"))
def walking_evaluation(ctx: SectionContext) -> None:
    ev = ctx.data
    ctx.doc.table(["vx cmd", "yaw cmd", "vx mean", "|vx err|", "yaw mean", "falls", "base z", "τ p99"],
                  [[c["vx_cmd"], c["yaw_cmd"], c["vx_mean"], c["vx_abs_error"], c["yaw_mean"], c["fall_rate"],
                    c["base_height_mean"], c["torque_abs_p99"]] for c in ev["commands"]])
    for f in ev.get("figures", []):
        path = Path(f) if Path(f).is_file() else ctx.paths.train / "figures" / Path(f).name  # run dir moved
        ctx.doc.figure(path, path.stem.replace("_", " "))
    if ev.get("video"):
        ctx.doc.link(Path(ev["video"]), "video of one robot (MP4)")


def spring_label(design_file: str | None) -> str:
    """A roll-out's spring for the table: none, or the design directory it came from (``mass_1``)."""
    return "none" if not design_file else str(Path(design_file).parent.name)


@report_section("rollouts", "summary.json", order=20, heading=(2, "2. Roll-outs at added base mass"),
                missing=("roll-outs", "make rollout"))
def rollouts(ctx: SectionContext) -> None:
    ctx.doc.table(["added mass [kg]", "walked with the spring of", "falls", "vx mean",
                   "share of motor samples at the limit", "max of motor |τ| [N·m]"],
                  [[m, spring_label(s.get("spring_design")), s["fall_rate"], s.get("vx_mean"),
                    s.get("fraction_at_motor_limit"), s["torque_abs_max"]] for m, s in ctx.data["masses"].items()])
    ctx.doc.figure(ctx.paths.rollouts / "torque_distributions.png", "Recorded motor torque per joint and added mass")


@report_section("design", "table1.md", order=30,
                heading=(2, "3. PEA design by Bayesian optimisation (Table I, Fig. 6)"),
                missing=("design optimisation", "make optimize"))
def design_table(ctx: SectionContext) -> None:
    ctx.doc.p(PAPER_TABLE_NOTE)
    ctx.doc.pre(ctx.files[0].read_text())


@report_section("design", "mass_*/theta.json", order=31)
def cost_maps(ctx: SectionContext) -> None:
    for theta in ctx.files:
        ctx.doc.figure(theta.parent / "cost_maps.png", f"Cost maps, {theta.parent.name} (BO green, grid optimum red)")


@report_section("design", "compare.json", order=32, heading=(3, "Optimiser comparison"))
def optimiser_comparison(ctx: SectionContext) -> None:
    compare, doc = ctx.data, ctx.doc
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
    design = ctx.paths.design
    for fig in sorted([*design.glob("compare*.png"), *design.glob("convergence*.png")]):
        doc.figure(fig, "Best J vs evaluations (median, quartiles over seeds)")


@report_section("eval", "velocity.json", order=40, heading=(2, "4. Maximum forward velocity, PEA vs baseline"),
                missing=("velocity protocol", "make velocity"))
def max_velocity(ctx: SectionContext) -> None:
    vel, doc = ctx.data, ctx.doc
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
    doc.figure(ctx.paths.eval / "velocity.png", "Measured vs commanded forward velocity")


@report_section("eval", "payload.json", order=45, heading=(2, "4b. Payload: capacity and the quasi-static ceiling"),
                missing=("payload capacity", "make payload"))
def payload_capacity(ctx: SectionContext) -> None:
    payload, doc = ctx.data, ctx.doc
    commands = payload["protocol"]["commands"]
    rows = []
    for variant, v in payload["variants"].items():
        rows.append([variant, v["capacity_kg"]["mean"], v["capacity_kg"]["ci95"], v["capacity_kg"]["seeds"]]
                    + [v["per_command"][c]["capacity_kg"]["mean"] for c in commands])
    doc.table(["variant", "capacity [kg]", "± 95 %", "seeds", *[f"{c} [kg]" for c in commands]], rows)
    proto = payload["protocol"]
    doc.p(f"Capacity: the largest added mass up to which at most {100 * proto['max_fall_rate']:g} % of "
          f"{proto['num_envs']} robots fall, for each of {', '.join(proto['required'])}; design mass "
          f"{payload['design_mass']:g} kg.")
    doc.figure(ctx.paths.eval / "payload.png", "Fall rate against added mass per command (PEA solid, baseline dashed)")


@report_section("eval", "statics.json", order=46, missing=("quasi-static ceiling", "make statics"))
def statics_ceiling(ctx: SectionContext) -> None:
    ctx.doc.figure(ctx.paths.eval / "statics.png", "Least peak motor torque that holds a stance, per added mass")


@report_section("eval", "cot.json", order=50, heading=(2, "5. Cost of transport (Fig. 7–8)"),
                missing=("cost of transport", "make cot"))
def cost_of_transport(ctx: SectionContext) -> None:
    cot = ctx.data
    ctx.doc.p(f"Turning points (lowest mass from which PEA stays below the baseline) per velocity: "
              f"{json.dumps(cot['turning_points'])}; paper: {json.dumps(cot['paper_turning_points'])}.")
    ctx.doc.figure(ctx.paths.eval / "cot.png", "COT, positive COT and electrical COT against added mass")


@report_section("eval", "closed_loop.json", order=60, heading=(2, "6. Closed-loop design check"),
                missing=("closed-loop check", "make closed-loop"))
def closed_loop_check(ctx: SectionContext) -> None:
    closed = ctx.data
    ctx.doc.p(f"J of the design {closed['design']} measured in closed loop (the motor torque the policy really "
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
    ctx.doc.table(["policy, spring", "J", "robust max of τ_m [N·m]", "energy E [W]", "fall rate"], rows)


@report_section("design", "mass_*_closed_loop/theta.json", order=61, heading=(3, "BO on the closed-loop objective"))
def closed_loop_bo(ctx: SectionContext) -> None:
    groups = ("hip_roll", "hip_pitch", "knee")
    rows = []
    for path in ctx.files:
        d = json.loads(path.read_text())
        rows.append([d.get("added_mass"), d.get("cost"), d.get("evaluations"),
                     *[d[g]["stiffness"] for g in groups], *[d[g]["rest_angle"] for g in groups]])
    ctx.doc.table(["mass [kg]", "best closed-loop J", "evaluations", "K hr", "K hp", "K kn", "q0 hr", "q0 hp",
                   "q0 kn"], rows)


@report_section("root", "codesign/compare.json", order=70, heading=(2, "7. Method comparison (co-design)"))
def codesign_comparison(ctx: SectionContext) -> None:
    """The ``codesign`` stage's methods after fine-tuning on held-out seeds (optional: skipped when not run)."""
    result, doc = ctx.data, ctx.doc
    doc.p(f"Each method's design fine-tuned at +{result['design_mass']:g} kg on the held-out seeds "
          f"{result['eval_seeds']}; mean ± 95 % CI over seeds (Student t).")
    rows = []
    for method, m in result["methods"].items():
        j, cap = m.get("closed_loop_J", {}), m.get("payload_capacity_kg", {})
        ratio = m.get("versus_replay", {}).get("J_ratio_paired", {}).get("ratio")
        rows.append([method, j.get("mean"), j.get("ci95"), j.get("seeds"), cap.get("mean"), cap.get("ci95"),
                     ratio, m.get("evaluations"), m.get("wall_s")])
    doc.table(["method", "closed-loop J", "± 95 %", "seeds", "payload [kg]", "± 95 %", "J / replay (paired)",
               "evaluations", "BO wall [s]"], rows)
    doc.figure(ctx.files[0].parent / "compare.png", "Closed-loop J, payload and maximum velocity per method")
