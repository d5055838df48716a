"""The network study: how loss, latency and stale information change LDRT against APF and the
synchronous ideal, written up in STUDY.md (generated, never typed by hand).

The story in files: the sweep files ``study-*.toml`` beside this module are the simulated
study (ideal engine, run by experiments.runner: resumable, 100 paired trials per point);
sets.py finds and loads them; crosscheck.py runs sampled points on the networked engine's
virtual clock and compares them with the ideal engine bit for bit; wall.py runs the real
network (wall clock over Zenoh) and stores what it measured; wall_predict.py replays those runs
on the ideal engine with the delays measured on another run (out of sample), wall_analysis.py
judges the predictions, wall_section.py and wall_figure.py write them up; results.py reads
everything back; figures.py draws the figures; findings/ applies the written-out rules;
report.py assembles STUDY.md; pipeline.py runs it all in order.
"""

from experiments.study.pipeline import run_study, run_wall_section

__all__ = ["run_study", "run_wall_section"]
