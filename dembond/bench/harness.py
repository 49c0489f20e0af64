"""`dembond bench`: throughput of the benchmark scenes, optionally beside the peer codes.

Every measurement is a fresh process (dembond.bench.worker, or the peer's own executable). Rounds
are interleaved (round 1: every scene and code, then round 2, ...) so that a slow patch of this
shared machine hits all codes alike; each ratio dembond/peer is taken within a round and the
median over rounds is reported. Compile and setup time never count in a throughput.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from dembond.io.atomic import atomic_write_text
from dembond.bench.scenes import SCENES, BenchScene

# Ask the worker for the general kernels: "all" (every specialisation off) or a comma-separated
# list of engine/specialise.py FLAG_NAMES (those off), to measure what each specialisation buys.
GENERAL_ENV = "DEMBOND_GENERAL_KERNELS"

SUMMARY_COLUMNS = [
    "scene", "code", "variant", "threads", "runs", "particles", "bonds", "contacts_per_particle", "steps",
    "compile_s", "setup_s", "stepping_s", "particle_steps_per_s", "min_particle_steps_per_s",
    "max_particle_steps_per_s", "bond_steps_per_s", "ratio_to_peer", "ratio_to_peer_by_round", "speedup_vs_general",
    "speedup_by_skip", "compile_by_family",
]


class BenchError(RuntimeError):
    """A benchmark run failed; the message holds the tail of its output."""


def machine_info() -> dict:
    import numba

    import dembond.kernels  # noqa: F401  (sets the threading-layer priority the workers use)

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "machine": platform.machine(), "python": platform.python_version(),
            "numba": numba.__version__, "numba_threading_layer_priority": list(numba.config.THREADING_LAYER_PRIORITY),
            "hostname": platform.node()}


def run_dembond(scene: BenchScene, threads: int, general: str | None = None, cold: bool = False) -> dict:
    """One measurement; general: None (the specialised kernels), "all", or one FLAG_NAMES value.
    cold: with an empty kernel cache of its own, so that the compile times are those of a first run."""
    env = dict(os.environ)
    env.pop(GENERAL_ENV, None)
    if general:
        env[GENERAL_ENV] = general
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="dembond-cold-cache-") as cache:
        if cold:
            env["NUMBA_CACHE_DIR"] = cache
        proc = subprocess.run([sys.executable, "-m", "dembond.bench.worker", scene.name, str(threads)],
                              capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise BenchError(f"dembond {scene.name} ({threads} threads) failed:\n{proc.stderr[-2000:]}")
    row = json.loads(proc.stdout.strip().splitlines()[-1])
    variant = ("-" if scene.kind == "pack" else "specialised" if general is None else
               "general" if general == "all" else f"without {general} skip")
    row.update(code="dembond", variant=variant, load_before=load)
    return row


def _median(rows, key):
    values = [r[key] for r in rows if r.get(key) is not None]
    return statistics.median(values) if values else None


def summarize(rows: list[dict]) -> list[dict]:
    """One line per (scene, code, variant, threads): medians over rounds, and the ratios taken
    round by round (dembond / peer at the same cores; specialised / general kernels)."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["scene"], row["code"], row.get("variant", "-"), row["threads"]), []).append(row)
    by_round = {(r["scene"], r["code"], r.get("variant", "-"), r["threads"], r["round"]): r for r in rows}
    table = []
    for (scene, code, variant, threads), members in groups.items():
        line = {"scene": scene, "code": code, "variant": variant, "threads": threads, "runs": len(members)}
        for key in ("particles", "bonds", "steps"):
            line[key] = members[0].get(key)
        for key in ("contacts_per_particle", "compile_s", "setup_s", "stepping_s", "particle_steps_per_s",
                    "bond_steps_per_s", "pack_s"):
            line[key] = _median(members, key)
        families = {f for r in members for f in r.get("compile_by_family") or {}}
        line["compile_by_family"] = {f: statistics.median([(r.get("compile_by_family") or {}).get(f, 0.0)
                                                           for r in members]) for f in families} or None
        rates = [r["particle_steps_per_s"] for r in members if r.get("particle_steps_per_s")]
        line["min_particle_steps_per_s"] = min(rates) if rates else None
        line["max_particle_steps_per_s"] = max(rates) if rates else None
        line["ratio_to_peer"] = None
        line["ratio_to_peer_by_round"] = None
        line["speedup_vs_general"] = None
        line["speedup_by_skip"] = None
        if code == "dembond" and variant == "specialised":
            by_peer = _peer_ratios(members, by_round, scene, threads)
            line["ratio_to_peer"] = {c: statistics.median(r) if r else None for c, r in by_peer.items()} or None
            line["ratio_to_peer_by_round"] = by_peer or None
            line["speedup_vs_general"] = _paired(members, by_round,
                                                 lambda r: (scene, "dembond", "general", threads, r))
            skips = sorted({key[2] for key in by_round if key[0] == scene and key[3] == threads
                            and key[2].startswith("without ")})
            line["speedup_by_skip"] = {v[len("without "):-len(" skip")]: _paired(
                members, by_round, lambda r, v=v: (scene, "dembond", v, threads, r)) for v in skips} or None
        table.append(line)
    return table


def _round_ratios(members, by_round, partner_key):
    """Each round's rate over its partner's in the same round, in round order."""
    ratios = []
    for row in sorted(members, key=lambda r: r["round"]):
        other = by_round.get(partner_key(row["round"]))
        if other and other.get("particle_steps_per_s") and row.get("particle_steps_per_s"):
            ratios.append(row["particle_steps_per_s"] / other["particle_steps_per_s"])
    return ratios


def _paired(members, by_round, partner_key):
    ratios = _round_ratios(members, by_round, partner_key)
    return statistics.median(ratios) if ratios else None


def _peer_ratios(members, by_round, scene, threads):
    """{peer code: dembond / peer round by round} at the same scene and core count."""
    codes = sorted({key[1] for key in by_round if key[0] == scene and key[3] == threads and key[1] != "dembond"})
    return {c: _round_ratios(members, by_round, lambda r, c=c: (scene, c, "-", threads, r)) for c in codes}


def format_table(table: list[dict]) -> str:
    wide = max([11] + [len(t["variant"]) for t in table])
    head = (f"{'scene':24s} {'code':9s} {'variant':{wide}s} {'thr':>3s} {'runs':>4s} {'N':>7s} {'bonds':>7s} "
            f"{'cont/p':>6s} {'compile':>7s} {'setup':>6s} {'stepping':>8s} {'M p-steps/s':>11s} "
            f"{'M b-steps/s':>11s}  ratios")
    lines = [head, "-" * len(head)]
    for t in table:
        rate = t.get("particle_steps_per_s")
        ratios = []
        if t.get("ratio_to_peer"):
            rounds = t.get("ratio_to_peer_by_round") or {}
            ratios += [f"x{v:.2f} vs {k} ({', '.join(f'{r:.2f}' for r in rounds.get(k, []))})"
                       for k, v in t["ratio_to_peer"].items() if v]
        if t.get("speedup_vs_general"):
            ratios.append(f"x{t['speedup_vs_general']:.2f} vs general")
        if t.get("speedup_by_skip"):
            ratios += [f"skipping {k} x{v:.2f}" for k, v in t["speedup_by_skip"].items() if v]
        if t["scene"].startswith("pack"):
            ratios.append(f"packed in {t['pack_s']:.1f} s")

        def num(v, fmt):
            return format(v, fmt) if v is not None else "-"
        lines.append(f"{t['scene']:24s} {t['code']:9s} {t['variant']:{wide}s} {t['threads']:>3d} {t['runs']:>4d} "
                     f"{num(t['particles'], ',d'):>7s} {num(t['bonds'], ',d'):>7s} "
                     f"{num(t['contacts_per_particle'], '.2f'):>6s} {num(t['compile_s'], '.2f'):>7s} "
                     f"{num(t['setup_s'], '.2f'):>6s} {num(t['stepping_s'], '.2f'):>8s} "
                     f"{num(rate / 1e6 if rate else None, '.3f'):>11s} "
                     f"{num(t['bond_steps_per_s'] / 1e6 if t.get('bond_steps_per_s') else None, '.2f'):>11s}  "
                     f"{', '.join(ratios)}")
    compiled = [t for t in table if sum((t.get("compile_by_family") or {}).values()) >= 0.5]
    if compiled:
        lines += ["", "compile time by kernel family [s] (medians; an empty cache with --cold):"]
        for t in compiled:
            parts = sorted(t["compile_by_family"].items(), key=lambda kv: -kv[1])
            lines.append(f"  {t['scene']:24s} {t['threads']} thr: {sum(v for _, v in parts):6.1f} = "
                         + " + ".join(f"{k} {v:.1f}" for k, v in parts if v >= 0.05))
    return "\n".join(lines)


def write_outputs(out_dir: Path, machine: dict, rows: list[dict], table: list[dict]) -> None:
    import csv
    import io

    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "bench.json", json.dumps({"machine": machine, "summary": table, "runs": rows},
                                                         indent=1) + "\n")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=SUMMARY_COLUMNS + ["pack_s", "cpu", "cores"], extrasaction="ignore")
    writer.writeheader()
    for line in table:
        flat = dict(line, cpu=machine["cpu"], cores=machine["cores"])
        for key in ("ratio_to_peer", "speedup_by_skip", "compile_by_family"):
            if isinstance(flat.get(key), dict):
                flat[key] = ";".join(f"{k}={v:.3f}" for k, v in flat[key].items() if v)
        if isinstance(flat.get("ratio_to_peer_by_round"), dict):
            flat["ratio_to_peer_by_round"] = ";".join(f"{k}={'/'.join(f'{r:.3f}' for r in v)}"
                                                      for k, v in flat["ratio_to_peer_by_round"].items() if v)
        writer.writerow(flat)
    atomic_write_text(out_dir / "bench.csv", buffer.getvalue())


def run_bench(scenes: list[BenchScene], threads: list[int], rounds: int, out_dir: Path, peers: bool = False,
              general: bool = False, cold: bool = False, echo=print) -> list[dict]:
    """Run every (scene, threads) case `rounds` times, interleaved; returns the summary table."""
    machine = machine_info()
    found = {}
    if peers:
        from dembond.bench import peers as peer_codes

        found = peer_codes.find_peers()
    if peers and not found:
        echo("no peer code found (see README: Peers side by side); running dembond only")
    rows: list[dict] = []

    def measure(rnd, scene, th, code, general_kernels=None):
        t0 = time.monotonic()
        if code == "dembond":
            row = run_dembond(scene, th, general_kernels, cold=cold)
        else:
            row = peer_codes.run_peer(code, scene, th, out_dir / "peers")
            row.update(threads=th, variant="-", scene=scene.name)
        row.update(round=rnd, seconds=time.monotonic() - t0)
        rows.append(row)
        rate = row.get("particle_steps_per_s")
        echo(f"round {rnd}/{rounds} {scene.name:24s} {code:9s} {row.get('variant', '-'):11s} {th} thr: "
             + (f"{rate / 1e6:.3f} M particle-steps/s" if rate else f"{row.get('pack_s', 0):.1f} s"))
        write_outputs(out_dir, machine, rows, summarize(rows))  # nothing lost if stopped
        return row

    for rnd in range(1, rounds + 1):
        for scene in scenes:
            for th in (threads if scene.kind == "run" else [max(threads)]):
                specialised = measure(rnd, scene, th, "dembond")
                if general and scene.kind == "run":  # every specialisation off, then each one alone
                    for variant in ["all"] + specialised.get("skipped", []):
                        measure(rnd, scene, th, "dembond", variant)
                for code in (peer_codes.peer_cases(scene) if peers else []):
                    if code in found:
                        measure(rnd, scene, th, code)
    table = summarize(rows)
    write_outputs(out_dir, machine, rows, table)
    return table


def select_scenes(names: tuple[str, ...]) -> list[BenchScene]:
    if not names:
        return list(SCENES)
    chosen = [s for s in SCENES if any(s.name == n or s.name.startswith(n) for n in names)]
    if not chosen:
        raise KeyError(", ".join(names))
    return chosen
