"""Outcome-table names used by perception, re-exported from mjx_bite.outcomes."""

from mjx_bite.outcomes import ACTION_NAMES, BACKGROUNDS, OutcomeTable, success_rate

NUM_ACTIONS = len(ACTION_NAMES)

__all__ = ["ACTION_NAMES", "BACKGROUNDS", "NUM_ACTIONS", "OutcomeTable", "success_rate"]
