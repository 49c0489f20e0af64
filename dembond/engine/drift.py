"""The energy-balance watch: a run whose ledger (MODEL.md section 9) stops balancing is stopped.

The balance kinetic + gravitational + contact + bond + dissipated + released - work_in keeps its
value at t = 0 up to the integrator's O(dt^2) error. Energy that appears from nothing (kinetic
energy rising without work in, the mark of a time step beyond a stability limit) shows as a
drift of the balance. The relative drift is |balance - balance(0)| over the largest magnitude any
ledger term reached so far, the quantity summary.json reports as energy.balance_drift_relative.

The watch is on when the deck sets time.max_energy_drift, and, with DEFAULT_LIMIT, whenever
time.allow_unstable is true: a time step above a stability limit is then accepted only as long as
the energy balance holds.
"""

import json

DEFAULT_LIMIT = 0.01  # with time.allow_unstable and no time.max_energy_drift: 1 % of the largest term
SUMMARY_FLAG = 0.01  # summary.json warns above this relative drift, whatever the deck says
TERMS = ("kinetic_energy", "gravitational_energy", "contact_energy", "bond_energy", "dissipated_energy",
         "released_energy", "work_in")


def drift_limit(time_section):
    """The relative drift at which the run stops, or None when it is not watched."""
    limit = time_section.get("max_energy_drift")
    if limit is None and time_section.get("allow_unstable"):
        return DEFAULT_LIMIT
    return limit


class DriftWatch:
    """Follows the balance sample by sample; its state goes into the checkpoint, so a resumed run
    measures the drift from the same origin and scale as the uninterrupted one."""

    def __init__(self, limit, saved=None):
        self.limit = limit
        state = json.loads(saved) if saved else {}
        self.balance0 = state.get("balance0")
        self.scale = state.get("scale", 0.0)

    def observe(self, values):
        """values: column -> value of one timeseries row; returns the relative drift (0 while
        every term is still zero)."""
        balance = values["energy_balance"]
        if self.balance0 is None:
            self.balance0 = balance
        self.scale = max(self.scale, *(abs(values[t]) for t in TERMS))
        return abs(balance - self.balance0) / self.scale if self.scale > 0.0 else 0.0

    def exceeded(self, drift):
        return self.limit is not None and drift > self.limit

    def saved(self):
        return json.dumps({"balance0": self.balance0, "scale": self.scale})
