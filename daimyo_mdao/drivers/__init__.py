"""Drivers of the framework: the Bayesian-optimisation driver of the outer and inner loops."""

from daimyo_mdao.drivers.bo_driver import DaimyoBODriver, EvaluatedSet
from daimyo_mdao.drivers.proposals import Plan, ProposalContext, ProposalStrategy, SurrogateProposal
from daimyo_mdao.drivers.settings import BOSettings

__all__ = ["BOSettings", "DaimyoBODriver", "EvaluatedSet", "Plan", "ProposalContext",
           "ProposalStrategy", "SurrogateProposal"]
