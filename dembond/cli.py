"""The dembond command line: a thin click layer over the deck, engine and analysis packages.

Exit codes (DECK.md): 0 success; 2 invalid deck or arguments; 3 the simulation became unstable;
1 anything else (an interrupted run that wrote its checkpoint included).
"""

import sys
from pathlib import Path

import click

from . import __version__

EXIT_ERROR = 1
EXIT_INVALID = 2
EXIT_UNSTABLE = 3


def _fail(message, code):
    click.echo(message, err=True)
    sys.exit(code)


def _load(deck_path):
    from .deck import DeckError, load_deck

    try:
        return load_deck(deck_path)
    except DeckError as err:
        _fail(err.format(), EXIT_INVALID)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dembond")
def main():
    """Discrete element simulation of bonded granular solids."""


@main.command()
@click.argument("deck_path", metavar="DECK", type=click.Path(dir_okay=False))
def validate(deck_path):
    """Check DECK (and the particle files it reads) and print it with every default filled in."""
    from .deck import DeckError, resolved_yaml
    from .engine.particles import check_particle_files

    deck = _load(deck_path)
    try:
        check_particle_files(deck)
    except DeckError as err:
        _fail(err.format(), EXIT_INVALID)
    _warn_units(deck)
    click.echo(resolved_yaml(deck), nl=False)


def _warn_units(deck):
    for issue in deck.unit_warnings:
        click.echo(f"warning: {issue.format()}", err=True)


@main.command()
@click.argument("path", required=False, default="")
def keys(path):
    """Print the deck reference: every key under PATH (a section or one key, e.g. `bonds` or
    `bonds.normal_stiffness`) with its meaning, unit, allowed range and default. Every value is SI."""
    from .deck.reference import find_keys, format_entry

    entries = find_keys(path)
    if not entries:
        from .deck.models import did_you_mean
        from .deck.reference import key_entries

        _fail(f"error: no deck key {path!r}" + did_you_mean(path, [e.dotted.replace("[]", "")
                                                                  for e in key_entries()]), EXIT_INVALID)
    click.echo("\n".join(format_entry(entry) for entry in entries))


@main.command()
@click.argument("deck_path", metavar="DECK", type=click.Path(dir_okay=False))
@click.option("--output", "-o", required=True, type=click.Path(dir_okay=False),
              help="The specimen to write (.h5), for a `file` particle source.")
def pack(deck_path, output):
    """Make the particles of DECK (every source; packings come out relaxed) and write them to OUTPUT."""
    from .deck import DeckError
    from .engine.packing import write_specimen
    from .engine.particles import build_particles

    if Path(output).suffix.lower() not in (".h5", ".hdf5"):
        _fail(f"error: --output must end in .h5 or .hdf5 (the file source reads those), got {output}",
              EXIT_INVALID)
    deck = _load(deck_path)
    deck_text = Path(deck_path).read_text(encoding="utf-8")
    reports = []
    try:
        particles = build_particles(deck, reports)
    except DeckError as err:
        _fail(err.format(), EXIT_INVALID)
    attrs = write_specimen(output, deck, particles, reports, deck_text)
    for report in reports:
        click.echo(report.format())
    click.echo(f"wrote {output}: {attrs['particles']} particles, mean coordination "
               f"{attrs['coordination']:.2f}, largest overlap {attrs['max_overlap']:.2e} x mean radius")


@main.command()
@click.argument("deck_path", metavar="DECK", type=click.Path(dir_okay=False))
@click.option("--overwrite", is_flag=True, help="Replace the outputs of an earlier run in the run directory.")
@click.option("--quiet", "-q", is_flag=True, help="No progress on the terminal (run.log still gets it).")
@click.option("--threads", type=click.IntRange(min=1), default=None,
              help="Threads to use (default: all cores for large scenes, one for small ones).")
def run(deck_path, overwrite, quiet, threads):
    """Validate DECK, simulate it and write runs/<name>/."""
    from .deck import DeckError, resolved_yaml
    from .engine.run import start_run
    from .io.provenance import make_provenance
    from .io.rundir import prepare_run_dir

    deck = _load(deck_path)
    deck_text = Path(deck_path).read_text(encoding="utf-8")
    resolved_text = resolved_yaml(deck)

    def prepare():  # once the directory's lock is held (engine/run.py start_run)
        prepare_run_dir(deck.output.dir, deck_text, resolved_text, make_provenance(deck_text, deck.seed, sys.argv),
                        overwrite)

    _simulate(lambda: start_run(deck, deck_text, resolved_text, deck.output.dir, quiet=quiet, threads=threads,
                                prepare=prepare), DeckError)


@main.command()
@click.argument("checkpoint", type=click.Path(dir_okay=False))
@click.option("--until", type=float, default=None, help="Run to this simulated time [s] instead of time.end.")
@click.option("--previous", is_flag=True,
              help="Resume from the checkpoint before CHECKPOINT (checkpoint.prev.h5), for a damaged CHECKPOINT; "
                   "the outputs are cut back to its step.")
@click.option("--quiet", "-q", is_flag=True, help="No progress on the terminal (run.log still gets it).")
@click.option("--threads", type=click.IntRange(min=1), default=None,
              help="Threads to use (default: all cores for large scenes, one for small ones).")
def resume(checkpoint, until, previous, quiet, threads):
    """Continue a run from its CHECKPOINT (runs/<name>/checkpoint.h5)."""
    from .engine.run import AlreadyFinished, ResumeError, resume_run
    from .io.checkpoint import CheckpointError

    try:
        _simulate(lambda: resume_run(checkpoint, until=until, quiet=quiet, threads=threads, previous=previous),
                  (CheckpointError, ResumeError))
    except AlreadyFinished as done:
        click.echo(str(done))


@main.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--plots", is_flag=True,
              help="Also write PNG plots (stress_strain, bonds_broken, energy, wear, specimen); needs dembond[plots].")
def summarize(run_dir, plots):
    """Summarize a finished (or partial) run directory: summary.json, summary.csv and a table.

    A sweep directory (one with a manifest.json) gets its table of parameters and summary
    quantities gathered again; --plots then draws each quantity's response to each parameter."""
    from .analysis.summary import SummaryError, format_summary_table, summarize_run, write_summary
    from .study.commands import is_study_dir

    if plots:
        from .analysis.plots import PlotsUnavailable, require_matplotlib

        try:
            require_matplotlib()
        except PlotsUnavailable as err:
            _fail(f"error: {err}", EXIT_INVALID)
    if is_study_dir(run_dir):
        from .study import commands

        _study(lambda: commands.summarize(run_dir, plots=plots, echo=click.echo))
        return
    try:
        summary = summarize_run(run_dir)
    except SummaryError as err:
        _fail(f"error: {err}", EXIT_INVALID)
    write_summary(run_dir, summary)
    click.echo(format_summary_table(summary))
    if plots:
        from .analysis.plots import write_plots

        for path in write_plots(run_dir, summary):
            click.echo(f"wrote {path}")


def _frame_slice(text):
    """'a:b:k' (Python slice of the frame indices, parts optional) or a single frame 'a'."""
    try:
        parts = [int(p) if p.strip() else None for p in text.split(":")]
        if len(parts) == 1:
            return slice(parts[0], None if parts[0] == -1 else parts[0] + 1)
        if len(parts) > 3 or (len(parts) == 3 and parts[2] == 0):
            raise ValueError
    except ValueError:
        _fail(f"error: --frames must be a:b:k (frame indices, as a Python slice: 0:10:2, ::5, -1), got {text!r}",
              EXIT_INVALID)
    return slice(*parts)


@main.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--frames", default=None, metavar="A:B:K",
              help="Only these frames of results.h5 (a Python slice of their indices: 0:10:2, ::5, -1).")
@click.option("--output", "-o", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Where to write the files (default: RUN_DIR/paraview).")
def export(run_dir, frames, out_dir):
    """Write the ParaView files (particles, bonds, cracks, walls: .vtp frames and .pvd collections)
    of RUN_DIR from its results.h5 and bonds_broken.csv."""
    from .analysis.export import export_run
    from .analysis.frames import NoFrames

    chosen = _frame_slice(frames) if frames is not None else slice(None)
    try:
        written = export_run(run_dir, out_dir, chosen)
    except NoFrames as err:
        _fail(f"error: {err}", EXIT_INVALID)
    for path in written:
        click.echo(f"wrote {path}")


@main.command()
@click.argument("scenes", nargs=-1)
@click.option("--threads", "threads", default="1,2", show_default=True,
              help="Comma-separated thread counts (peers: MPI ranks) to run each scene with.")
@click.option("--rounds", type=click.IntRange(min=1), default=3, show_default=True,
              help="Interleaved rounds; the table reports medians and per-round ratios.")
@click.option("--peers", is_flag=True, help="Also run the installed peer codes (LAMMPS, LIGGGHTS) on the same scenes.")
@click.option("--general", is_flag=True,
              help="Also run the general kernels, and each specialisation switched off alone, to measure what they "
                   "buy.")
@click.option("--cold", is_flag=True,
              help="Start every dembond run with an empty kernel cache: the compile time of each kernel family.")
@click.option("--accuracy", is_flag=True, help="Run time against error instead: time-step sweeps (Pareto table, plot).")
@click.option("--quick", is_flag=True, help="With --accuracy: a small sweep (seconds).")
@click.option("--output", "-o", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Where to write bench.csv / bench.json (default: bench-results/<date-time>).")
@click.option("--list", "list_only", is_flag=True, help="List the scenes and exit.")
def bench(scenes, threads, rounds, peers, general, cold, accuracy, quick, out_dir, list_only):
    """Benchmark throughput on SCENES (default: all; names or prefixes, see --list)."""
    import time as _time

    from .bench.scenes import SCENES

    if list_only:
        for scene in SCENES:
            click.echo(f"{scene.name:24s} configs/bench/{scene.deck}  timed steps {scene.timed_steps}")
        return
    out = Path(out_dir or Path("bench-results") / _time.strftime("%Y%m%d-%H%M%S"))
    if accuracy:
        from .bench.accuracy import run_accuracy

        run_accuracy(out, quick=quick, echo=click.echo)
        click.echo(f"wrote {out}")
        return
    from .bench.harness import BenchError, format_table, run_bench, select_scenes

    try:
        thread_counts = sorted({int(t) for t in threads.split(",")})
        if min(thread_counts) < 1:
            raise ValueError
    except ValueError:
        _fail(f"error: --threads must be a comma-separated list of positive integers, got {threads!r}", EXIT_INVALID)
    try:
        chosen = select_scenes(scenes)
    except KeyError:
        _fail(f"error: no benchmark scene matches {' '.join(scenes)} (see dembond bench --list)", EXIT_INVALID)
    try:
        table = run_bench(chosen, thread_counts, rounds, out, peers=peers, general=general, cold=cold,
                          echo=click.echo)
    except BenchError as err:
        _fail(f"error: {err}", EXIT_ERROR)
    click.echo(format_table(table))
    click.echo(f"wrote {out / 'bench.csv'} and {out / 'bench.json'}")


@main.command()
@click.option("--quick", is_flag=True, help="Only the quick subset of the cases (about 2 minutes).")
@click.option("--case", "case_names", multiple=True, metavar="NAME",
              help="Run this case (repeatable); see --list.")
@click.option("--output", "-o", "out_dir", type=click.Path(file_okay=False), default="verify",
              show_default=True, help="Directory for verify.json, verify.md and figures/.")
@click.option("--list", "list_only", is_flag=True, help="List the cases and exit.")
def verify(quick, case_names, out_dir, list_only):
    """Run the validation cases through the engine and write a report (exit 1 if any row fails)."""
    from .verify.case import all_cases
    from .verify.runner import UnknownCaseError, select, verify as run_verify

    if list_only:
        for case in all_cases().values():
            click.echo(f"{case.name:<24} {'quick' if case.quick else 'full '}  {case.title}")
        return
    try:
        select(case_names, quick)
    except UnknownCaseError as err:
        _fail(f"error: {err}", EXIT_INVALID)
    results = run_verify(Path(out_dir), case_names, quick, argv=sys.argv, echo=click.echo)
    if not all(r.passed for r in results):
        sys.exit(EXIT_ERROR)


def _study_options(command):
    from .study.backends import BACKENDS

    command = click.option("--scheduler", default=None, metavar="ADDRESS",
                           help="With --backend dask: submit to this running scheduler (tcp://host:8786) "
                                "instead of starting a LocalCluster.")(command)
    command = click.option("--workers", type=click.IntRange(min=1), default=None,
                           help="Worker processes (local, dask LocalCluster; default: one per core) or "
                                "array tasks at once (slurm).")(command)
    return click.option("--backend", type=click.Choice(BACKENDS), default="local", show_default=True,
                        help="Where the cases run.")(command)


@main.command()
@click.argument("sweep_path", metavar="SWEEP", type=click.Path(dir_okay=False))
@_study_options
def sweep(sweep_path, backend, workers, scheduler):
    """Run every case of the sweep file SWEEP and gather their summary quantities into one table.

    Running it again resumes: finished cases are kept, unfinished ones resume from their
    checkpoints, failed ones are retried."""
    from .study import commands

    sys.exit(_study(lambda: commands.sweep(sweep_path, backend, workers, scheduler, echo=click.echo)))


@main.command()
@click.argument("calibrate_path", metavar="CALIBRATE", type=click.Path(dir_okay=False))
@_study_options
def calibrate(calibrate_path, backend, workers, scheduler):
    """Find the bond parameters with which a protocol deck reproduces the target values of the
    calibration file CALIBRATE; writes the iteration history and the calibrated deck."""
    from .study import commands

    sys.exit(_study(lambda: commands.calibrate(calibrate_path, backend, workers, scheduler, echo=click.echo)))


def _study(action):
    """Run a study command; bad input exits 2 with its message, Ctrl-C exits 1 (cases checkpointed)."""
    from .deck import DeckError
    from .study.errors import StudyError

    try:
        return action()
    except DeckError as err:
        _fail(err.format(), EXIT_INVALID)
    except StudyError as err:
        _fail(f"error: {err}", EXIT_INVALID)
    except KeyboardInterrupt:
        _fail("interrupted: the running cases wrote checkpoints; run the same command again to resume",
              EXIT_ERROR)


def _simulate(start, invalid_error):
    """Run start(); map the engine's outcomes onto exit codes with a message and no traceback."""
    from .engine.run import Interrupted, format_summary_table
    from .engine.system import UnstableError
    from .io.lock import RunLockedError
    from .io.rundir import RunDirExistsError

    sys.unraisablehook = _quiet_hdf5_teardown
    try:
        summary = start()
    except invalid_error as err:
        _fail(err.format() if hasattr(err, "format") else f"error: {err}", EXIT_INVALID)
    except (RunLockedError, RunDirExistsError) as err:
        _fail(f"error: {err}", EXIT_INVALID)
    except UnstableError:
        sys.exit(EXIT_UNSTABLE)  # the engine already printed where and what to change
    except Interrupted as stop:
        if getattr(stop, "hdf5_failed", False):
            _exit_past_hdf5(EXIT_ERROR)
        sys.exit(EXIT_ERROR)  # the engine already printed why and how to continue
    except OSError as err:  # before the run could start: the run directory cannot be made or written
        from .engine.run import describe_os_error

        click.echo(f"error: cannot write the run directory: {describe_os_error(err)}", err=True)
        if getattr(err, "hdf5_failed", False):
            _exit_past_hdf5(EXIT_ERROR)
        sys.exit(EXIT_ERROR)
    click.echo(format_summary_table(summary))


def _quiet_hdf5_teardown(unraisable):
    """An HDF5 file that could not be flushed (a full disk) fails again in each object's destructor;
    the run has reported the failure once, so these echoes are dropped."""
    if isinstance(unraisable.exc_value, RuntimeError) and "h5py" in repr(unraisable.object):
        return
    sys.__unraisablehook__(unraisable)


def _exit_past_hdf5(code):
    """Exit without the interpreter's teardown, after an HDF5 write failed (the free-space check in
    io/hdf5.py came too late, another process filled the disk): HDF5's exit handlers crash (SIGSEGV)
    on the file it could not close. Everything else the run wrote is flushed and closed by now."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
