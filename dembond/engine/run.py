"""Drive a run: advance in jitted chunks between output events, write outputs, checkpoint, resume.

Every event is tied to a step number (never to wall time), so an interrupted and resumed run
samples, writes frames and checkpoints at exactly the steps the uninterrupted run does. The last
step of a run is sampled (and gets a frame) even off the sampling grid; a resume that extends the
run drops that off-grid row, so a run in pieces has the rows of the uninterrupted run.

A run or resume holds its run directory's lock (io/lock.py) from before it writes anything until
it ends. An output that cannot be written (disk full, read-only, a path that is a file) ends the
run as "interrupted", with the reason in run_info.json and the command that continues it.
"""

import contextlib
import errno
import json
import math
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from .. import __version__
from ..analysis.export import export_new_frames
from ..analysis.summary import format_summary_table, summarize_run, write_summary
from ..deck.errors import dotted
from ..deck.plausible import suspect_hint
from ..io.atomic import atomic_path, atomic_write_text, remove_leftover_temps
from ..io.checkpoint import CheckpointDamagedError, CheckpointError, previous_path, read_checkpoint
from ..io.events import EventWriter
from ..io.lock import RunLock
from ..io.results import ResultsWriter
from ..io.timeseries import TimeseriesWriter
from ..kernels.bonds import BOND_INTACT, BOND_LOST, BOND_SHEAR, BOND_TENSILE, bond_frequency_bound
from ..kernels.observe import count_contacts
from .bonding import form_bonds
from .frames import bond_properties, frame_record, scene_properties
from .drift import DriftWatch, drift_limit
from .ledger import LEDGER_COLUMNS, ledger
from .progress import Progress
from .setup import GROUP_PRESCRIBED
from .snapshot import load_checkpoint, save_checkpoint
from .stability import check_state, explain_instability, nonfinite_is_unstable
from .system import UnstableError

EVENT_MODES = {BOND_TENSILE: "tensile", BOND_SHEAR: "shear", BOND_LOST: "lost"}
CHUNK_TARGET_S = 0.5  # wall time per jitted chunk: responsive to signals, negligible Python overhead
BASE_COLUMNS = ["time", "step", "bonds_intact", "broken_tensile", "broken_shear", "lost", "kinetic_energy",
                "coordination", "contacts"] + LEDGER_COLUMNS


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived, or an output could not be written; the message (already shown)
    says where the run stopped and how to continue it (CLI exit code 1)."""


class ResumeError(Exception):
    """A resume refused before it changed anything: --until in the past, outputs missing or
    damaged (CLI exit code 2)."""


class AlreadyFinished(Exception):
    """Nothing to do: the run ended already; the message says when and how to extend it (exit 0)."""


# errno values of a failed write: the run stops as interrupted (exit 1) rather than refused (exit 2).
WRITE_FAILURES = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG, errno.EIO,
                  errno.ENOTDIR, errno.EISDIR, errno.EEXIST}


def steps_for(interval, dt):
    return max(1, int(round(interval / dt)))


def end_step_for(end_time, dt):
    return max(1, int(math.ceil(end_time / dt * (1.0 - 1e-12))))


def timeseries_columns(scene):
    cols = list(BASE_COLUMNS)
    for name in scene.wall_names:
        cols += [f"{name}_{c}" for c in ("x", "y", "z", "fx", "fy", "fz")]
    for name, kind in zip(scene.group_names, scene.group_kind):
        cols += [f"{name}_{c}" for c in (("fx", "fy", "fz") if kind == GROUP_PRESCRIBED else ("ux", "uy", "uz"))]
    return cols


class RunController:
    def __init__(self, system, scene, resolved, run_dir, *, deck_text, resolved_text, resume_attrs=None,
                 until=None, quiet=False):
        self.system = system
        self.scene = scene
        self.resolved = resolved
        self.run_dir = Path(run_dir)
        self.deck_text = deck_text
        self.resolved_text = resolved_text
        dt = system.dt
        out = resolved["output"]
        self.sample_steps = steps_for(out["sample_every"], dt)
        self.frame_steps = steps_for(out["frames_every"], dt) if out["frames_every"] > 0 else 0
        self.checkpoint_steps = steps_for(out["checkpoint_every"], dt)
        attrs = resume_attrs or {}
        if until is not None:
            self.end_step = end_step_for(until, dt)
        else:  # a resumed run keeps the end it had (an earlier --until included)
            self.end_step = int(attrs.get("end_step", end_step_for(resolved["time"]["end"], dt)))
        self.stop = resolved.get("stop") or {}
        self.columns = timeseries_columns(scene)
        resume_step = int(system.step[0]) if resume_attrs is not None else None
        self.bond_spec = resolved.get("bonds")
        self.formation_step = (int(math.ceil(self.bond_spec["formation_time"] / dt * (1.0 - 1e-12)))
                               if self.bond_spec else None)
        self.bonds_formed = self.bond_spec is not None and (self.formation_step == 0 or
                                                            int(system.step[0]) >= self.formation_step)
        self.reported_state = system.bond_state.copy()  # events up to now are in bonds_broken.csv
        self.broken = int(np.count_nonzero((system.bond_state == BOND_TENSILE) | (system.bond_state == BOND_SHEAR)))
        self.material_names = list(resolved["materials"])
        self.seed = resolved["seed"]
        self.timing = json.loads(attrs.get("timing", "{}")) or dict(
            wall_time_s=0.0, stepping_time_s=0.0, compile_time_s=0.0, setup_time_s=0.0)
        self.peak_wall_force = json.loads(attrs.get("peak_wall_force", "{}")) or {n: 0.0 for n in scene.wall_names}
        self.drift = DriftWatch(drift_limit(resolved["time"]), attrs.get("energy_watch"))
        self.status = "running"
        self.stop_reason = None
        self.interrupt_reason = None
        self.last_row = None
        sample_keep = frame_keep = resume_step
        if resume_step is not None and resume_step < self.end_step:
            # the run goes on: an end sample or frame off its grid belonged to an end now past
            sample_keep = resume_step if resume_step % self.sample_steps == 0 else resume_step - 1
            frame_keep = resume_step if self.frame_steps and resume_step % self.frame_steps == 0 else resume_step - 1
        self.timeseries = TimeseriesWriter(self.run_dir / "timeseries.csv", self.columns, resume_step=sample_keep)
        bonds = dict(bond_i=system.bond_i, bond_j=system.bond_j) if self.bonds_formed else {}
        self.results = ResultsWriter(self.run_dir / "results.h5", ids=np.arange(system.n), radius=system.radius,
                                     observables=self.columns[2:], resume_step=sample_keep,
                                     frame_resume_step=frame_keep, **bonds)
        self.results.add_static(scene_properties(system, scene, self.material_names))
        if self.bonds_formed:
            self.results.add_static(bond_properties(system))
        # ParaView files follow results.h5 at each checkpoint (analysis/export.py); on resume the
        # frames up to the checkpoint have theirs already.
        self.paraview = out.get("paraview", True) and self.frame_steps > 0
        self.exported_up_to = frame_keep if frame_keep is not None else -1
        self.events = EventWriter(self.run_dir / "bonds_broken.csv", resume_step=resume_step)
        self.progress = Progress(self.run_dir / "run.log", self.end_step, dt, quiet=quiet,
                                 stop_rules=bool(self.stop.get("broken_fraction") or self.stop.get("force_drop")))
        self._signal = None
        self._chunk = 1

    # --- events ---------------------------------------------------------------------------------

    def _sample(self, step):
        on_grid = step % self.sample_steps == 0  # else the end's sample, dropped if the run is extended
        s = self.system
        kinetic, energies = ledger(s)
        contacts = int(count_contacts(s.pos, s.radius, s.row_start, s.nbr, *s.bonded_contact_pairs()[:2]))
        counts = np.bincount(s.bond_state, minlength=4)
        row = [s.time, step, int(counts[BOND_INTACT]), int(counts[BOND_TENSILE]), int(counts[BOND_SHEAR]),
               int(counts[BOND_LOST]), kinetic, 2.0 * contacts / s.n, contacts] + energies
        for w, name in enumerate(self.scene.wall_names):
            row += [float(x) for x in s.wall_pos[w]] + [float(f) for f in s.wall_force[w]]
            if on_grid:
                self.peak_wall_force[name] = max(self.peak_wall_force[name], float(np.linalg.norm(s.wall_force[w])))
        for k, kind in enumerate(self.scene.group_kind):
            members = self.scene.group(k)
            if kind == GROUP_PRESCRIBED:
                row += [float(x) for x in s.force[members].sum(axis=0)]
            else:
                row += [float(x) for x in s.pos[members].mean(axis=0) - self.scene.group_ref_pos[k]]
        self.timeseries.write(row)
        self.results.write_observables(step, s.time, row[2:])
        self.last_row = row
        self._watch_energy(dict(zip(self.columns, row)))
        return row

    def _watch_energy(self, values):
        drift = self.drift.observe(values)
        if not self.drift.exceeded(drift):
            return
        time_section = self.resolved["time"]
        accepted = time_section.get("max_energy_drift")
        why = (f"time.max_energy_drift = {accepted:g}" if accepted is not None else
               f"the limit {self.drift.limit:g} that time.allow_unstable runs keep unless time.max_energy_drift "
               f"says otherwise")
        raise UnstableError(
            f"simulation became unstable at step {int(self.system.step[0])} (t = {self.system.time:.6g} s): the "
            f"energy balance drifted by {100 * drift:.3g} % of the largest energy term (kinetic energy "
            f"{values['kinetic_energy']:.4g} J, work in {values['work_in']:.4g} J), beyond {why}: energy is "
            f"appearing from nothing. Reduce time.dt (now {self.system.dt:.4g} s; dt: auto stays within the "
            f"stability limits), or accept this drift with time.max_energy_drift: {_round_up(drift):g}")

    def _stop_condition(self, row):
        fraction = self.stop.get("broken_fraction")
        formed = self.system.bond_i.shape[0]
        if fraction is not None and formed and (row[3] + row[4]) >= fraction * formed:
            return f"{row[3] + row[4]} of {formed} bonds broken (stop.broken_fraction = {fraction})"
        drop = self.stop.get("force_drop")
        if drop:
            name = drop["wall"]
            w = self.scene.wall_names.index(name)
            force = float(np.linalg.norm(self.system.wall_force[w]))
            peak = self.peak_wall_force[name]
            if peak > 0.0 and force < drop["fraction"] * peak:
                return (f"force on wall '{name}' fell to {force:.4g} N, below {drop['fraction']} of its peak "
                        f"{peak:.4g} N")
        return None

    def _events(self, step):
        """Output due at this step; returns True when the run should end here."""
        at_end = step >= self.end_step
        if self.bond_spec is not None and not self.bonds_formed and step >= self.formation_step:
            self._form_bonds()
        if step % self.sample_steps == 0 or at_end:
            row = self._sample(step)
            reason = self._stop_condition(row)
            if reason:
                self.stop_reason = reason
                at_end = True
        if self.frame_steps and (step % self.frame_steps == 0 or at_end):
            s = self.system
            self.results.write_frame(step, s.time, s.pos, s.vel, s.omega,
                                     bond_state=s.bond_state if self.bonds_formed else None,
                                     extra=frame_record(s, self.bonds_formed))
        if step % self.checkpoint_steps == 0 or at_end:
            self.checkpoint()
        return at_end

    def _form_bonds(self):
        s = self.system
        m = form_bonds(s, self.bond_spec, self.material_names, self.seed)
        omega, particle = bond_frequency_bound(s.n, s.bond_i, s.bond_j, s.radius, s.pos, s.inv_mass, s.inv_inertia,
                                               s.bond_radius, s.bond_kn, s.bond_kt)
        limit = 2.0 / (omega * math.sqrt(1.0 + max(s.damp_t, s.damp_r)))  # as setup.choose_time_step
        if s.dt >= limit:
            raise UnstableError(
                f"the {m} bonds formed at t = {s.time:.6g} s are unstable with dt = {s.dt:.4g} s: their limit "
                f"2/omega_max (/ sqrt(1 + particle damping)) = {limit:.4g} s (stiffest at particle {particle}); "
                f"set time.dt below {0.2 * limit:.4g} s or soften bonds.normal_stiffness / shear_stiffness")
        self.bonds_formed = True
        self.reported_state = s.bond_state.copy()
        self.results.add_bonds(s.bond_i, s.bond_j)
        self.results.add_static(bond_properties(s))
        self.progress.message(f"formed {m} bonds at step {int(s.step[0])} (t = {s.time:.6g} s)")

    def _report_events(self):
        """Append the breaks and losses since the last call to bonds_broken.csv, in (step, bond) order."""
        s = self.system
        new = np.flatnonzero(s.bond_state != self.reported_state)
        if new.size == 0:
            return
        new = new[np.lexsort((new, s.bond_event_step[new]))]
        for b in new:
            step = int(s.bond_event_step[b])
            self.events.write(step * s.dt, step, int(b), int(s.bond_i[b]), int(s.bond_j[b]),
                              EVENT_MODES[int(s.bond_state[b])], s.bond_event_pos[b], float(s.bond_event_sigma[b]),
                              float(s.bond_event_tau[b]))
        self.reported_state[new] = s.bond_state[new]
        self.broken += int(np.count_nonzero(s.bond_state[new] != BOND_LOST))

    def checkpoint(self):
        self.timeseries.flush()
        self.events.flush()
        self.results.flush()
        self._export_paraview()
        attrs = dict(deck_yaml=self.deck_text, resolved_yaml=self.resolved_text, code_version=__version__,
                     timing=json.dumps(self.timing), peak_wall_force=json.dumps(self.peak_wall_force),
                     end_step=self.end_step, energy_watch=self.drift.saved())
        with nonfinite_is_unstable(self.system):  # NaN/inf state: keep the last good checkpoint, exit 3
            save_checkpoint(self.run_dir / "checkpoint.h5", self.system, self.scene, attrs)
        self.write_run_info()

    def _export_paraview(self):
        """The ParaView files of the frames written since the last checkpoint (before the checkpoint
        itself, so a resume never skips a frame's files)."""
        if not self.paraview:
            return
        step = int(self.system.step[0])
        export_new_frames(self.run_dir, after_step=self.exported_up_to)
        self.exported_up_to = step

    def write_run_info(self):
        s = self.system
        info = dict(status=self.status, steps=int(s.step[0]), time=s.time, end_step=self.end_step,
                    dt=s.dt, dt_source=self.scene.dt_info["dt_source"],
                    rayleigh_time=self.scene.dt_info["rayleigh_time"], bond_limit=self.scene.dt_info["bond_limit"],
                    n_particles=s.n, n_walls=len(self.scene.wall_names), neighbour_rebuilds=s.rebuilds,
                    bonds_formed=int(s.bond_i.shape[0]) if self.bonds_formed else None,
                    stop_reason=self.stop_reason, threads=_threads(), warnings=self.scene.dt_info.get("warnings", []),
                    **self.timing)
        if self.interrupt_reason:
            info["interrupt_reason"] = self.interrupt_reason
        text = json.dumps(info, indent=2) + "\n"
        try:
            atomic_write_text(self.run_dir / "run_info.json", text)
        except OSError:
            if self.status == "running":
                raise
            _overwrite_in_place(self.run_dir / "run_info.json", text)  # a full disk may still take that

    # --- the loop -------------------------------------------------------------------------------

    def _on_signal(self, signum, _frame):
        self._signal = signum

    def run(self, fresh):
        """Run to the end; returns the summary. Raises Interrupted or UnstableError."""
        started = time.monotonic()
        # Only the main thread may install handlers; a run in a worker thread (a Dask task) goes
        # without the Ctrl-C checkpoint and resumes from its last periodic one if killed.
        in_main = threading.current_thread() is threading.main_thread()
        previous = ({sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
                    if in_main else {})
        info = self.scene.dt_info
        self.progress.message(
            f"{'starting' if fresh else 'resuming'} {self.run_dir} at step {int(self.system.step[0])}: "
            f"{self.system.n} particles, {len(self.scene.wall_names)} walls, dt = {self.system.dt:.4g} s "
            f"(set by {info['dt_source']}; Rayleigh time {info['rayleigh_time']:.4g} s), {self.end_step} steps")
        for warning in info.get("warnings", []) if fresh else []:
            self.progress.message(f"warning: {warning}", always=True)
        try:
            self._loop(fresh, started)
            self.status = "stopped" if self.stop_reason else "finished"
            self._add_wall_time(started)
            self.write_run_info()
            self.timeseries.close()
            self.events.close()
            self.results.close()
            summary = summarize_run(self.run_dir)
            write_summary(self.run_dir, summary)
        except UnstableError as err:
            self._unstable(err, started)
            raise
        except OSError as err:
            self._output_failed(err, started)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        if self.stop_reason:
            self.progress.message(f"stopped early: {self.stop_reason}")
        self.progress.message(f"finished at step {int(self.system.step[0])} (t = {self.system.time:.6g} s)")
        self.progress.close()
        return summary

    def _loop(self, fresh, started):
        done = self._events(int(self.system.step[0])) if fresh else int(self.system.step[0]) >= self.end_step
        while not done:
            step = int(self.system.step[0])
            target = min(self._next(step, self.sample_steps), self._next(step, self.checkpoint_steps),
                         self._next(step, self.frame_steps) if self.frame_steps else self.end_step,
                         self.formation_step if not self.bonds_formed and self.bond_spec else self.end_step,
                         self.end_step)
            while step < target and self._signal is None:
                n = min(target - step, self._chunk)
                t0 = time.monotonic()
                self.system.run(n)
                check_state(self.system)  # no non-finite state reaches an output (stability.py)
                spent = time.monotonic() - t0
                self.timing["stepping_time_s"] += spent
                self._chunk = max(1, int(n * CHUNK_TARGET_S / spent)) if spent > 0 else 2 * n
                step = int(self.system.step[0])
                self._report_events()
                self.progress.update(step, self._status_line())
            done = self._events(step)  # before an interrupt too: resume takes this step's events as done
            if self._signal is not None and not done:
                self._interrupt(started)

    def _status_line(self):
        """What the progress line shows of the physics: the last sample's kinetic energy, the broken
        fraction and the largest wall force now."""
        formed = self.system.bond_i.shape[0] if self.bonds_formed else 0
        forces = np.linalg.norm(self.system.wall_force, axis=1) if len(self.scene.wall_names) else None
        return dict(kinetic=self.last_row[6] if self.last_row else None, broken=self.broken, formed=formed,
                    wall_force=float(forces.max()) if forces is not None else None)

    def _unstable(self, err, started):
        self.status = "unstable"
        try:
            self._report_events()
            self.events.flush()
            self.timeseries.flush()
            self.results.flush()
            self._export_paraview()  # the frames before the blow-up, to look at what went wrong
            self._add_wall_time(started)
            self.write_run_info()
        except OSError:
            pass  # the instability is the news; a full disk as well would only hide it
        message = explain_instability(str(err), self.system, self.scene, self.resolved["time"])  # + bond advice
        message += suspect_hint(self.scene.dt_info.get("suspect_keys", []))
        self.progress.message(f"error: {message}", always=True)
        self.progress.close()

    def _output_failed(self, err, started):
        """An output could not be written: say so in one line, mark the run interrupted (run_info.json
        is rewritten in place if need be) and raise Interrupted. The checkpoints are written
        atomically, so the last one is whole, and resume cuts every output back to its step."""
        self.status = "interrupted"
        self.interrupt_reason = f"output failed: {describe_os_error(err)}"
        self._add_wall_time(started)
        with contextlib.suppress(OSError):
            self.write_run_info()
        checkpoint = self.run_dir / "checkpoint.h5"
        where = f"at step {int(self.system.step[0])} (t = {self.system.time:.6g} s)"
        if checkpoint.is_file():
            hint = (f"free space or fix the directory, then continue from its last checkpoint with: "
                    f"dembond resume {checkpoint}")
        else:
            hint = "it wrote no checkpoint yet: fix the directory and run the deck again"
        self.progress.message(f"error: the run stopped {where}: {self.interrupt_reason}; {hint}", always=True)
        self.progress.close()
        stop = Interrupted(self.interrupt_reason)
        stop.hdf5_failed = getattr(err, "hdf5_failed", False)
        raise stop from None

    def _interrupt(self, started):
        self.status = "interrupted"
        name = signal.Signals(self._signal).name
        self.interrupt_reason = f"{name} received"
        self._add_wall_time(started)
        self.checkpoint()
        self.progress.message(
            f"{name} received: checkpoint written at step {int(self.system.step[0])} (t = {self.system.time:.6g} s); "
            f"continue with: dembond resume {self.run_dir / 'checkpoint.h5'}", always=True)
        self.progress.close()
        raise Interrupted(name)

    def _add_wall_time(self, started):
        self.timing["wall_time_s"] += time.monotonic() - started

    @staticmethod
    def _next(step, every):
        return (step // every + 1) * every


def _threads():
    import numba

    return numba.get_num_threads()


def _round_up(x, digits=2):
    """x rounded up to `digits` significant digits (a limit that accepts x as printed)."""
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / scale * (1.0 - 1e-12)) * scale


def describe_os_error(err):
    """'results.h5: [Errno 28] No space left on device' (h5py's errors name no file: their text)."""
    text = f"[Errno {err.errno}] {err.strerror}" if err.errno is not None and err.strerror else str(err)
    return f"{err.filename}: {text}" if err.filename else " ".join(text.split())


def _overwrite_in_place(path, text):
    """Rewrite a small file in place, for when the atomic rewrite's temp file does not fit: the
    blocks the truncation frees take the new text."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        os.write(fd, text.encode("utf-8"))
    finally:
        os.close(fd)


def resolved_dict(resolved_text):
    return yaml.safe_load(resolved_text)


def _check_end(deck, dt):
    steps = deck.time.end / dt
    if steps < 1.0:
        raise deck.error_at(("time", "end"), f"time.end = {deck.time.end!r} s is shorter than one time step "
                                             f"(dt = {dt:.4g} s): the run would do nothing"
                                             + suspect_hint([dotted(i.key_path) for i in deck.unit_warnings]))


def start_run(deck, deck_text, resolved_text, run_dir, quiet=False, threads=None, prepare=None):
    """Build the system for a validated deck and run it in run_dir.

    Nothing is written before the system is built, so a deck refused by the engine (a time step
    above a stability limit, a particle file that does not read) leaves no trace. prepare(), if
    given, makes the run directory (io.rundir.prepare_run_dir) once the lock is held."""
    from .setup import build_system

    t0 = time.monotonic()
    system, scene = build_system(deck)
    _check_end(deck, system.dt)
    system.threads = threads
    t1 = time.monotonic()
    with RunLock(run_dir):
        if prepare is not None:
            prepare()
        remove_leftover_temps(run_dir)
        t2 = time.monotonic()
        system.initialise()  # compiles the kernels on first use (cached on disk afterwards)
        t3 = time.monotonic()
        controller = RunController(system, scene, resolved_dict(resolved_text), run_dir, deck_text=deck_text,
                                   resolved_text=resolved_text, quiet=quiet)
        controller.timing.update(setup_time_s=t1 - t0, compile_time_s=t3 - t2)
        controller.timing["wall_time_s"] += (t1 - t0) + (t3 - t2)
        return controller.run(fresh=True)


def _damaged_message(err, checkpoint_path):
    """The damage, and what the previous checkpoint offers."""
    prev = previous_path(checkpoint_path)
    try:
        system_arrays, _ = read_checkpoint(prev)
    except CheckpointError:
        return f"{err}; no intact previous checkpoint ({prev.name}) to fall back on"
    step = int(system_arrays["system/step"][0])
    return (f"{err}; the previous checkpoint {prev} (step {step}) is intact: continue from it with "
            f"'dembond resume {checkpoint_path} --previous' (the outputs are cut back to its step)")


def _load(path, notes):
    from .snapshot import load_checkpoint

    try:
        return load_checkpoint(path, notes)
    except CheckpointDamagedError as err:
        raise CheckpointDamagedError(_damaged_message(err, path)) from None


def _finished_message(system, end_step, run_dir):
    info_path = Path(run_dir) / "run_info.json"
    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        info = {}
    step = int(system.step[0])
    if info.get("steps") != step:
        return None  # killed after its last checkpoint: resuming completes run_info.json and the summary
    if step >= end_step and info.get("status") == "finished":
        how = "already finished"
    elif info.get("status") == "stopped":
        how = f"already stopped early ({info.get('stop_reason')})"
    else:
        return None
    return f"{run_dir}: {how} at t = {system.time:.6g} s (step {step}); use --until T to extend it"


def resume_run(checkpoint_path, until=None, quiet=False, threads=None, previous=False):
    """Continue the run of checkpoint_path (with previous: from the checkpoint before it).

    Raises AlreadyFinished when there is nothing to do (no file is touched), ResumeError for an
    --until that is not ahead of the run, CheckpointError for a missing or damaged checkpoint."""
    if until is not None and not (math.isfinite(until) and until > 0):
        raise ResumeError(f"--until must be a positive, finite time in seconds, got {until}")
    checkpoint_path = Path(checkpoint_path)
    run_dir = checkpoint_path.parent
    source = previous_path(checkpoint_path) if previous else checkpoint_path
    if previous and not source.is_file():
        raise CheckpointError(f"there is no previous checkpoint {source}")
    notes = []
    stamp = _stamp(source) if source.is_file() else None  # a missing file: _load says so
    system, scene, attrs = _load(source, notes)
    end_step = int(attrs["end_step"]) if until is None else end_step_for(until, system.dt)
    step = int(system.step[0])
    if until is not None and end_step < step:
        raise ResumeError(f"--until {until!r} s is before the run's current time t = {system.time:.6g} s "
                          f"(step {step}): give a later time to extend it")
    finished = _finished_message(system, end_step, run_dir) if until is None or end_step == step else None
    if finished:
        raise AlreadyFinished(finished)
    with RunLock(run_dir):
        if _stamp(source) != stamp:  # written between the look and the lock: take the newer state
            system, scene, attrs = _load(source, notes)
        remove_leftover_temps(run_dir)
        if previous:  # the damaged newest checkpoint gives way to the one resumed from
            with atomic_path(checkpoint_path) as tmp:
                shutil.copyfile(source, tmp)
        system.threads = threads
        try:
            controller = RunController(system, scene, resolved_dict(attrs["resolved_yaml"]), run_dir,
                                       deck_text=attrs["deck_yaml"], resolved_text=attrs["resolved_yaml"],
                                       resume_attrs=attrs, until=until, quiet=quiet)
        except OSError as err:
            if err.errno in WRITE_FAILURES:
                raise
            raise ResumeError(f"cannot resume {run_dir}: an output is damaged: {describe_os_error(err)}") from None
        except (ValueError, KeyError, RuntimeError) as err:
            raise ResumeError(f"cannot resume {run_dir}: {err}") from None
        for note in notes:
            controller.progress.message(note, always=True)
        return controller.run(fresh=False)


def _stamp(path):
    st = os.stat(path)
    return st.st_ino, st.st_mtime_ns, st.st_size


__all__ = ["AlreadyFinished", "Interrupted", "ResumeError", "RunController", "UnstableError",
           "format_summary_table", "resume_run", "start_run"]
