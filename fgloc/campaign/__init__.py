"""Campaigns: many flights of one drone over one site (or several), solved as one.

:mod:`~fgloc.campaign.config` reads campaign.yaml; :mod:`~fgloc.campaign.flightjob` is one
flight's job (linearise, eliminate its own variables onto the shared ones, back-substitute);
:mod:`~fgloc.campaign.solve` the coordinator's Levenberg-Marquardt over the shared variables;
:mod:`~fgloc.campaign.executor` where the jobs run (process pool, Dask);
:mod:`~fgloc.campaign.run` ``fgloc campaign``'s outputs; :mod:`~fgloc.campaign.simulate`
simulated campaigns.
"""
from fgloc.campaign.config import Campaign, load_campaign

__all__ = ["Campaign", "load_campaign"]
