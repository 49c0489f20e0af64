"""verify.json, verify.md and the figures of a verification run; the terminal table."""

from __future__ import annotations

import json
import math
from pathlib import Path

from dembond.io.atomic import atomic_write_text
from dembond.io.provenance import make_provenance

from dembond.engine.materials import TEST_FAULT, TEST_FAULT_ENV as FAULT_ENV


def _cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def machine_and_code(argv):
    """The machine, the code version and git commit (io/provenance.py), and any planted fault."""
    prov = make_provenance("", 0, argv)
    import numba

    return {"dembond_version": prov["dembond_version"], "git_commit": prov["git_commit"],
            "git_dirty": prov["git_dirty"], "versions": prov["versions"], "hostname": prov["hostname"],
            "platform": prov["platform"], "cpu": _cpu_model(), "cpu_count": prov["cpu_count"],
            "numba_threads": numba.config.NUMBA_NUM_THREADS, "started_utc": prov["started_utc"],
            "argv": prov["argv"], "test_fault": TEST_FAULT}


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def _g(x, digits=4):
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def _error_text(row):
    if row.error is None:
        return "-"
    if row.check == "rel" or (row.check == "range" and row.expected):
        return f"{row.error:+.2e}"
    return f"{row.error:+.2e} (abs)"


def write_json(path: Path, meta, results):
    cases = []
    for r in results:
        cases.append({"name": r.name, "title": r.title, "group": r.group, "source": r.source, "proves": r.proves,
                      "passed": r.passed, "elapsed_s": r.elapsed_s, "error": r.error, "notes": r.notes,
                      "rows": [row.as_dict() for row in r.rows],
                      "figures": [f.name for f in r.figures]})
    rows = [row.as_dict() for r in results for row in r.rows]
    doc = {"meta": meta, "passed": all(r.passed for r in results), "cases": cases, "rows": rows}
    atomic_write_text(path, json.dumps(_clean(doc), indent=1) + "\n")


def _plot(fig, path: Path, plt):
    figure, ax = plt.subplots(figsize=(6.0, 4.0))
    styles = {"line": dict(linestyle="-", marker=None), "dashed": dict(linestyle="--", marker=None, color="0.3"),
              "points": dict(linestyle="none", marker="o", markersize=3.5),
              "paper": dict(linestyle=":", marker="x", markersize=4.0)}
    for s in fig.series:
        x, y = s["x"], s["y"]
        if s["style"] == "points" and len(x) > 80:   # a marker per step hides the reference line
            every = math.ceil(len(x) / 80)
            x, y = x[::every], y[::every]
        ax.plot(x, y, label=s["label"], **styles[s["style"]])
    if fig.logx:
        ax.set_xscale("log")
    if fig.logy:
        ax.set_yscale("log")
    ax.set_xlabel(fig.xlabel)
    ax.set_ylabel(fig.ylabel)
    ax.set_title(fig.title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def write_figures(out_dir: Path, results):
    """PNG per figure under out_dir/figures; returns {figure name: relative path}, or None without
    matplotlib (the report then says so)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for r in results:
        for fig in r.figures:
            path = fig_dir / f"{fig.name}.png"
            _plot(fig, path, plt)
            written[fig.name] = f"figures/{path.name}"
    return written


def _md_escape(text):
    return str(text).replace("|", "\\|")


def write_markdown(path: Path, meta, results, figures):
    rows = [row for r in results for row in r.rows]
    failed = [row for row in rows if not row.passed]
    lines = ["# dembond verification report", ""]
    verdict = "PASS" if all(r.passed for r in results) else "FAIL"
    lines += [f"**{verdict}**: {len(results)} cases, {len(rows)} checked quantities, {len(failed)} failed.", ""]
    commit = meta.get("git_commit") or "unknown"
    dirty = " (with uncommitted changes)" if meta.get("git_dirty") else ""
    lines += [f"- dembond {meta.get('dembond_version')}, git commit `{commit}`{dirty}",
              f"- machine: {meta.get('cpu') or meta.get('platform')}, {meta.get('cpu_count')} cores, "
              f"{meta.get('hostname')}; {meta.get('platform')}",
              f"- started {meta.get('started_utc')}, total {meta.get('total_time_s', 0.0):.0f} s; "
              f"command: `{' '.join(meta.get('argv') or [])}`"]
    if meta.get("test_fault"):
        lines.append(f"- **a planted test fault was active: {FAULT_ENV}={meta['test_fault']}** "
                     "(this report does not describe the released physics)")
    if figures is None:
        lines.append("- figures: not drawn (matplotlib is not installed; `pip install dembond[plots]`)")
    lines += ["", "How to read it: every row is one quantity a case measured from its runs, against an "
              "expected value with its source. `check` says how it is compared: `rel` |got/expected - 1| "
              "<= tolerance, `abs` |got - expected| <= tolerance, `<=` got at most the bound, `[a, b]` "
              "got within the range. `reference` says what the expected value is: a closed form, the "
              "paper's published result, a model identity (symmetry, conservation, balance), an order of "
              "convergence, or the deck's own target. docs/verification.md explains every case.", ""]
    lines += ["## Cases", "", "| case | title | rows | failed | time [s] | result |", "|---|---|---|---|---|---|"]
    for r in results:
        nfail = sum(not row.passed for row in r.rows)
        lines.append(f"| [{r.name}](#{r.name}) | {_md_escape(r.title)} | {len(r.rows)} | {nfail} | "
                     f"{r.elapsed_s:.1f} | {'pass' if r.passed else '**FAIL**'} |")
    if failed:
        lines += ["", "## Failed rows", "", "| case | quantity | expected | got | error | check | source |",
                  "|---|---|---|---|---|---|---|"]
        for row in failed:
            lines.append(f"| {row.case} | {_md_escape(row.quantity)} | {_g(row.expected)} | {_g(row.got)} | "
                         f"{_error_text(row)} | {row.tolerance_text()} | {_md_escape(row.source)} |")
    for r in results:
        lines += ["", f"## {r.name}", "", f"**{_md_escape(r.title)}**. {_md_escape(r.proves)}.", "",
                  f"Source: {_md_escape(r.source)}. Time: {r.elapsed_s:.1f} s.", ""]
        if r.error:
            lines += [f"The case stopped with an error: `{_md_escape(r.error)}`.", ""]
        lines += ["| quantity | expected | got | error | check | reference | source | pass |",
                  "|---|---|---|---|---|---|---|---|"]
        for row in r.rows:
            lines.append(f"| {_md_escape(row.quantity)} | {_g(row.expected, 6)} | {_g(row.got, 6)} | "
                         f"{_error_text(row)} | {row.tolerance_text()} | {row.reference} | {_md_escape(row.source)} | "
                         f"{'yes' if row.passed else '**NO**'} |")
        for fig in r.figures:
            if figures and fig.name in figures:
                lines += ["", f"![{_md_escape(fig.title)}]({figures[fig.name]})"]
        notes = [n for n in r.notes if not n.startswith("Traceback")]
        if notes:
            lines += [""] + [f"- {_md_escape(n)}" for n in notes]
    atomic_write_text(path, "\n".join(lines) + "\n")


def terminal_table(results, width=30):
    """The table `dembond verify` prints: one line per row."""
    head = (f"{'case':<22} {'quantity':<58} {'expected':>12} {'got':>12} {'error':>11} {'tolerance':>12} pass  "
            f"source")
    out = [head, "-" * len(head)]
    for r in results:
        for row in r.rows:
            q = row.quantity if len(row.quantity) <= 58 else row.quantity[:55] + "..."
            src = row.source if len(row.source) <= width else row.source[:width - 3] + "..."
            out.append(f"{row.case:<22} {q:<58} {_g(row.expected, 6):>12} {_g(row.got, 6):>12} "
                       f"{_error_text(row).replace(' (abs)', 'a'):>11} {row.tolerance_text():>12} "
                       f"{'yes ' if row.passed else 'NO  '}  {src}")
    return "\n".join(out)
