"""Outcome-table names used by perception (no simulation import)."""

from mjx_bite.constants import ACTION_NAMES, BACKGROUNDS, NUM_ACTIONS
from mjx_bite.outcome_table import OutcomeTable, success_rate

__all__ = ["ACTION_NAMES", "BACKGROUNDS", "NUM_ACTIONS", "OutcomeTable", "success_rate"]
