"""The controller classes every entry point accepts."""

from . import _core

CONTROLLERS = (_core.SMPC, _core.ReachingLawSMC)
