"""`dembond verify`: the validation cases as a user command, with a report (docs/verification.md)."""
