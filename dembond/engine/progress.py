"""Progress reporting: a live line on a terminal, plain periodic lines otherwise, and run.log."""

import sys
import time

TTY_INTERVAL_S = 0.25
PLAIN_INTERVAL_S = 10.0


def _clock(seconds):
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "--:--"
    seconds = int(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


BAR_WIDTH = 20


def _bar(fraction):
    filled = int(round(BAR_WIDTH * min(max(fraction, 0.0), 1.0)))
    return "[" + "#" * filled + "-" * (BAR_WIDTH - filled) + "]"


class Progress:
    """Reports the share of simulated time done (percentage and bar), steps, rate (steps/s), ETA and
    what the physics is doing (kinetic energy, broken fraction of the bonds, largest wall force).

    run.log is a courtesy: when it cannot be written (a full disk) the terminal still gets every
    line, and the run's own error handling reports the failure of the outputs that matter."""

    def __init__(self, log_path, end_step, dt, stream=None, quiet=False, stop_rules=False):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.quiet = quiet
        self.log = open(log_path, "a", encoding="utf-8")
        self.end_step = end_step
        self.dt = dt
        self.stop_rules = stop_rules
        self._last_report = 0.0
        self._last_log = time.monotonic()
        self._rate_ref = None  # (wall time, step) where the rate is measured from

    def _log(self, line):
        if self.log is None:
            return
        try:
            self.log.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {line}\n")
            self.log.flush()
        except OSError:
            self._drop_log()

    def _drop_log(self):
        log, self.log = self.log, None
        try:
            log.close()
        except OSError:
            pass

    def message(self, text, always=False):
        """A line for the user and the log; `always` prints it even when quiet (errors, interrupts)."""
        self._log(text)
        if always or not self.quiet:
            if self.tty:
                self.stream.write("\r\033[K")
            self.stream.write(text + "\n")
            self.stream.flush()

    def _line(self, step, status, rate):
        fraction = step / self.end_step if self.end_step else 1.0
        eta = (self.end_step - step) / rate if rate else None
        sooner = " (stop rules may end it sooner)" if self.stop_rules else ""
        parts = [f"{_bar(fraction)} {100 * fraction:5.1f} %  "
                 f"t = {step * self.dt:.6g} of {self.end_step * self.dt:.6g} s",
                 f"step {step}/{self.end_step}  {rate:,.0f} steps/s  ETA {_clock(eta)}{sooner}"]
        status = status or {}
        if status.get("kinetic") is not None:
            parts.append(f"KE {status['kinetic']:.3g} J")
        if status.get("formed"):
            parts.append(f"broken {status['broken'] / status['formed']:.1%}")
        if status.get("wall_force") is not None:
            parts.append(f"max wall force {status['wall_force']:.3g} N")
        return "  ".join(parts)

    def update(self, step, status=None, force=False):
        """status: dict(kinetic [J], broken, formed [bonds], wall_force [N]); absent keys are left out."""
        now = time.monotonic()
        if self._rate_ref is None:
            self._rate_ref = (now, step)
            return
        elapsed = now - self._rate_ref[0]
        rate = (step - self._rate_ref[1]) / elapsed if elapsed > 0 else 0.0
        if now - self._last_log >= PLAIN_INTERVAL_S or force:
            self._last_log = now
            line = self._line(step, status, rate)
            self._log(line)
            if not self.tty and not self.quiet:
                self.stream.write(line + "\n")
                self.stream.flush()
        if self.tty and not self.quiet and (now - self._last_report >= TTY_INTERVAL_S or force):
            self._last_report = now
            self.stream.write("\r\033[K" + self._line(step, status, rate))
            self.stream.flush()

    def close(self):
        if self.tty and not self.quiet:
            self.stream.write("\n")
        if self.log is not None:
            self._drop_log()
